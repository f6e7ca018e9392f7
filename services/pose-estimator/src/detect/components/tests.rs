use super::*;
use opencv::core::{CV_8UC1, CV_32S, Mat};
use opencv::imgproc;
use opencv::prelude::*;

/// A deterministic image with bright specks, bars, diagonals and a saturated block.
fn test_image(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 33) as u32
    };
    let mut img: Vec<u8> = (0..w * h).map(|_| (next() % 30) as u8).collect();
    for _ in 0..40 {
        let (x, y) = (next() as usize % w, next() as usize % h);
        let (bw, bh) = (1 + next() as usize % 9, 1 + next() as usize % 5);
        for yy in y..(y + bh).min(h) {
            for xx in x..(x + bw).min(w) {
                if next() % 4 != 0 {
                    img[yy * w + xx] = 40 + (next() % 216) as u8;
                }
            }
        }
    }
    for k in 0..20.min(h).min(w) {
        img[k * w + k] = 255; // a diagonal line: 8-connected only
    }
    img
}

/// OpenCV's components of `region`: (area, bbox in image coordinates), raster order.
fn opencv_components(img: &[u8], w: usize, h: usize, region: Rect, t: f64) -> Vec<Component> {
    let mat = Mat::new_rows_cols_with_data(h as i32, w as i32, img).unwrap();
    assert_eq!(mat.typ(), CV_8UC1);
    let roi = Mat::roi(&mat, region).unwrap();
    let mut binary = Mat::default();
    imgproc::threshold(&roi, &mut binary, t, 255.0, imgproc::THRESH_BINARY).unwrap();
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(
        &binary,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        CV_32S,
    )
    .unwrap();
    let mut v: Vec<Component> = (1..n)
        .map(|l| {
            let s = |c| *stats.at_2d::<i32>(l, c).unwrap();
            Component {
                area_px: s(imgproc::CC_STAT_AREA) as u32,
                bbox: Rect::new(
                    s(imgproc::CC_STAT_LEFT) + region.x,
                    s(imgproc::CC_STAT_TOP) + region.y,
                    s(imgproc::CC_STAT_WIDTH),
                    s(imgproc::CC_STAT_HEIGHT),
                ),
            }
        })
        .collect();
    v.sort_by_key(|c| (c.bbox.y, c.bbox.x, c.area_px));
    v
}

#[test]
fn components_match_opencv_threshold_and_connected_components() {
    let (w, h) = (97, 61);
    let mut finder = ComponentFinder::default();
    for seed in 0..20 {
        let img = test_image(w, h, seed);
        let view = GrayImage::new(&img, w as u32, h as u32, w as u32).unwrap();
        for (region, t) in [
            (Rect::new(0, 0, w as i32, h as i32), 39.5),
            (Rect::new(13, 7, 50, 40), 100.0),
            (Rect::new(40, 20, 57, 41), 39.0),
        ] {
            let mut ours = Vec::new();
            finder.find(&view, region, bright_from(t), &mut ours);
            // Raster order of the first pixel: a component's first run starts its box's
            // top row, so sorting OpenCV's by (top, left of the first run) is the same order
            // up to components sharing a top row; compare as sorted sets.
            let mut sorted = ours.clone();
            sorted.sort_by_key(|c| (c.bbox.y, c.bbox.x, c.area_px));
            assert_eq!(
                sorted,
                opencv_components(&img, w, h, region, t),
                "seed {seed}, region {region:?}"
            );
            assert!(ours.windows(2).all(|p| p[0].bbox.y <= p[1].bbox.y));
        }
    }
}

#[test]
fn thresholds_follow_opencv_rounding_and_edges() {
    assert_eq!(bright_from(39.9), 40);
    assert_eq!(bright_from(40.0), 41);
    assert_eq!(bright_from(-3.0), 0);
    assert_eq!(bright_from(255.0), 256);
    // A region reaching past the image is clipped; nothing is bright above 255.
    let img = vec![200u8; 10 * 10];
    let view = GrayImage::new(&img, 10, 10, 10).unwrap();
    let mut out = Vec::new();
    let mut finder = ComponentFinder::default();
    finder.find(&view, Rect::new(5, 5, 20, 20), bright_from(100.0), &mut out);
    assert_eq!(
        out,
        [Component {
            area_px: 25,
            bbox: Rect::new(5, 5, 5, 5)
        }]
    );
    out.clear();
    finder.find(&view, Rect::new(0, 0, 10, 10), bright_from(255.0), &mut out);
    assert!(out.is_empty());
}

#[test]
fn long_rows_skip_dark_chunks_but_find_every_run() {
    // Runs at chunk boundaries, across them and at the row's end.
    let mut row = vec![0u8; 100];
    for x in [0, 31, 32, 33, 63, 64, 99] {
        row[x] = 50;
    }
    let mut runs = Vec::new();
    scan_row(&row, 50, |a, b| runs.push((a, b)));
    assert_eq!(runs, [(0, 1), (31, 34), (63, 65), (99, 100)]);
}

#[test]
fn diagonal_touches_and_u_shapes_join_and_a_dark_gap_splits() {
    // 0: U shape (two bars joined at the bottom: labels merge late); 1: diagonal pair;
    // 2: two blocks one dark column apart.
    let rows = [
        "#.#...#.......##.##",
        "#.#....#......##.##",
        "###...........##.##",
    ];
    let (w, h) = (rows[0].len(), rows.len());
    let img: Vec<u8> = rows
        .iter()
        .flat_map(|r| r.bytes().map(|c| if c == b'#' { 200 } else { 10 }))
        .collect();
    let view = GrayImage::new(&img, w as u32, h as u32, w as u32).unwrap();
    let mut out = Vec::new();
    ComponentFinder::default().find(&view, Rect::new(0, 0, w as i32, h as i32), 100, &mut out);
    let c = |area, x, y, bw, bh| Component {
        area_px: area,
        bbox: Rect::new(x, y, bw, bh),
    };
    assert_eq!(
        out,
        [
            c(7, 0, 0, 3, 3),
            c(2, 6, 0, 2, 2),
            c(6, 14, 0, 2, 3),
            c(6, 17, 0, 2, 3)
        ]
    );
}
