//! The chessboard: inner-corner counts, square size and its corners in board coordinates.

use crate::CalibError;

/// The square sizes `--square-mm` accepts, millimetres. The board's corners go to OpenCV
/// as 32-bit floats: a size far below 0.1 mm rounds them together (or to zero, which fails
/// OpenCV's own checks), and no printed board has squares above a metre.
pub const SQUARE_MM_RANGE: std::ops::RangeInclusive<f64> = 0.1..=1000.0;

/// A planar chessboard described by its inner corners (where four squares meet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Inner corners per row (along the board's x axis).
    pub cols: u32,
    /// Inner corners per column (along the board's y axis).
    pub rows: u32,
    /// Side of one square, millimetres.
    pub square_mm: f64,
}

impl Board {
    /// A board from `--board COLSxROWS` and `--square-mm S`.
    pub fn parse(size: &str, square_mm: f64) -> Result<Self, CalibError> {
        let bad = |reason: String| CalibError::BadArgument {
            arg: "--board",
            reason,
        };
        let (c, r) = size.split_once(['x', 'X']).ok_or_else(|| {
            bad(format!(
                "\"{size}\" is not COLSxROWS (inner corners, e.g. 9x6)"
            ))
        })?;
        let parse = |s: &str| {
            s.trim().parse::<u32>().map_err(|_| {
                bad(format!(
                    "\"{size}\" is not COLSxROWS (inner corners, e.g. 9x6)"
                ))
            })
        };
        if size.trim_start().starts_with('-') {
            return Err(bad(format!(
                "\"{size}\": the counts of inner corners are positive whole numbers, \
                 COLSxROWS (squares - 1 each way, e.g. 9x6)"
            )));
        }
        let (cols, rows) = (parse(c)?, parse(r)?);
        if !(3..=100).contains(&cols) || !(3..=100).contains(&rows) {
            return Err(bad(format!(
                "{cols}x{rows}: each count of inner corners must be within [3, 100]"
            )));
        }
        if cols == rows {
            return Err(bad(format!(
                "{cols}x{rows}: a square board is ambiguous under rotation; use one with \
                 different counts (e.g. 9x6)"
            )));
        }
        if !SQUARE_MM_RANGE.contains(&square_mm) {
            return Err(CalibError::BadArgument {
                arg: "--square-mm",
                reason: format!(
                    "must be within [{}, {}] mm, got {square_mm:?}",
                    SQUARE_MM_RANGE.start(),
                    SQUARE_MM_RANGE.end()
                ),
            });
        }
        Ok(Board {
            cols,
            rows,
            square_mm,
        })
    }

    /// Number of inner corners.
    pub fn corner_count(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    /// The inner corners in board coordinates (mm, z = 0), row by row, left to right: the
    /// order `findChessboardCorners` reports them in.
    pub fn object_points_mm(&self) -> Vec<[f64; 3]> {
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols)
                    .map(move |c| [c as f64 * self.square_mm, r as f64 * self.square_mm, 0.0])
            })
            .collect()
    }

    /// `COLSxROWS`.
    pub fn size_name(&self) -> String {
        format!("{}x{}", self.cols, self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_inner_corners_and_lists_them_row_by_row() {
        let b = Board::parse("9x6", 25.0).unwrap();
        assert_eq!((b.cols, b.rows, b.corner_count()), (9, 6, 54));
        let p = b.object_points_mm();
        assert_eq!(p[1], [25.0, 0.0, 0.0]);
        assert_eq!(p[9], [0.0, 25.0, 0.0]);
        assert_eq!(p[53], [200.0, 125.0, 0.0]);
    }

    #[test]
    fn rejects_bad_boards_naming_the_argument() {
        for (size, mm, arg) in [
            ("9-6", 25.0, "--board"),
            ("9x", 25.0, "--board"),
            ("2x6", 25.0, "--board"),
            ("7x7", 25.0, "--board"),
            ("-3x5", 25.0, "--board"),
            ("9x6", 0.0, "--square-mm"),
            ("9x6", 1e-300, "--square-mm"),
            ("9x6", 0.09, "--square-mm"),
            ("9x6", -3.0, "--square-mm"),
            ("9x6", 1000.5, "--square-mm"),
            ("9x6", f64::NAN, "--square-mm"),
            ("9x6", f64::INFINITY, "--square-mm"),
        ] {
            let e = Board::parse(size, mm).unwrap_err();
            assert!(e.to_string().starts_with(arg), "{size} {mm}: {e}");
            assert!(e.is_bad_input());
        }
    }
}
