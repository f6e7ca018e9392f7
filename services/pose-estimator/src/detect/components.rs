//! 8-connected components of the pixels above a threshold, with their area and bounding box,
//! found from horizontal runs: each row is scanned for bright runs (32 pixels at a time are
//! skipped when none of them is bright, the common case for a dark frame with a few LEDs),
//! runs touching a run of the row above (8-connectivity: overlapping or diagonal) are joined
//! with union-find. The work is proportional to the pixels scanned plus the bright runs, and
//! nothing is allocated once the scratch vectors have grown.
//!
//! Same components, areas and boxes as OpenCV's `threshold(THRESH_BINARY)` followed by
//! `connectedComponentsWithStats(connectivity 8)`, without building the binary and label
//! images; components come in raster order of their first pixel.

use super::blobs::GrayImage;
use opencv::core::Rect;

/// Pixels skipped at once while looking for the start of a bright run.
const SKIP_CHUNK_PX: usize = 32;

/// A connected component of bright pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Component {
    /// Number of bright pixels.
    pub area_px: u32,
    /// Bounding box, image coordinates.
    pub bbox: Rect,
}

/// A bright run [x0, x1) of row y (image coordinates) and its provisional label.
#[derive(Debug, Clone, Copy)]
struct Run {
    y: i32,
    x0: i32,
    x1: i32,
    label: u32,
}

/// Finds components; keeps its scratch vectors between calls.
#[derive(Debug, Default)]
pub struct ComponentFinder {
    runs: Vec<Run>,
    parent: Vec<u32>,
    slot: Vec<u32>,
    boxes: Vec<[i32; 4]>,
}

/// The least pixel value that counts as bright for OpenCV's `THRESH_BINARY` at `threshold_dn`
/// on 8-bit pixels (bright: value > floor(threshold)); 256 when no value is.
pub fn bright_from(threshold_dn: f64) -> u16 {
    let t = threshold_dn.floor();
    if t < 0.0 {
        0
    } else if t >= 255.0 {
        256
    } else {
        t as u16 + 1
    }
}

impl ComponentFinder {
    /// Appends to `out` the components of pixels >= `bright` (see [`bright_from`]) in
    /// `region` (clipped to the image), in raster order of their first pixel.
    pub fn find(
        &mut self,
        image: &GrayImage<'_>,
        region: Rect,
        bright: u16,
        out: &mut Vec<Component>,
    ) {
        let region = region & Rect::new(0, 0, image.width as i32, image.height as i32);
        self.runs.clear();
        self.parent.clear();
        if region.width <= 0 || region.height <= 0 || bright > 255 {
            return;
        }
        let (x0, x1) = (region.x as usize, (region.x + region.width) as usize);
        let mut prev = 0..0; // runs of the row above
        for y in region.y..region.y + region.height {
            let start = y as usize * image.stride as usize;
            let row = &image.data[start + x0..start + x1];
            let first = self.runs.len();
            scan_row(row, bright as u8, |a, b| {
                self.runs.push(Run {
                    y,
                    x0: x0 as i32 + a as i32,
                    x1: x0 as i32 + b as i32,
                    label: u32::MAX,
                });
            });
            self.link_row(first, prev.clone());
            prev = first..self.runs.len();
        }
        self.collect(out);
    }

    /// Labels the runs from `first` on, joining those touching a run of `above`.
    fn link_row(&mut self, first: usize, above: std::ops::Range<usize>) {
        let mut k = above.start;
        for i in first..self.runs.len() {
            let Run { x0, x1, .. } = self.runs[i];
            // Runs above that end before this one starts (minus the diagonal) never touch
            // this or a later run of the row.
            while k < above.end && self.runs[k].x1 < x0 {
                k += 1;
            }
            let mut j = k;
            while j < above.end && self.runs[j].x0 <= x1 {
                let other = self.runs[j].label;
                let label = self.runs[i].label;
                self.runs[i].label = if label == u32::MAX {
                    self.root(other)
                } else {
                    self.union(label, other)
                };
                j += 1;
            }
            if self.runs[i].label == u32::MAX {
                let label = self.parent.len() as u32;
                self.parent.push(label);
                self.runs[i].label = label;
            }
        }
    }

    fn root(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let up = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = up;
            a = up;
        }
        a
    }

    fn union(&mut self, a: u32, b: u32) -> u32 {
        let (ra, rb) = (self.root(a), self.root(b));
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        self.parent[hi as usize] = lo;
        lo
    }

    /// One component per root, in the order of the first run of each (raster order).
    fn collect(&mut self, out: &mut Vec<Component>) {
        self.slot.clear();
        self.slot.resize(self.parent.len(), u32::MAX);
        let base = out.len();
        let mut boxes = std::mem::take(&mut self.boxes);
        boxes.clear();
        for i in 0..self.runs.len() {
            let run = self.runs[i];
            let root = self.root(run.label) as usize;
            if self.slot[root] == u32::MAX {
                self.slot[root] = (out.len() - base) as u32;
                out.push(Component {
                    area_px: 0,
                    bbox: Rect::default(),
                });
                boxes.push([run.x0, run.y, run.x1, run.y + 1]);
            }
            let s = self.slot[root] as usize;
            out[base + s].area_px += (run.x1 - run.x0) as u32;
            let b = &mut boxes[s];
            *b = [b[0].min(run.x0), b[1], b[2].max(run.x1), run.y + 1];
        }
        for (c, b) in out[base..].iter_mut().zip(&boxes) {
            c.bbox = Rect::new(b[0], b[1], b[2] - b[0], b[3] - b[1]);
        }
        self.boxes = boxes;
    }
}

/// Calls `run(a, b)` for every maximal run [a, b) of `row` with values >= `bright`.
fn scan_row(row: &[u8], bright: u8, mut run: impl FnMut(usize, usize)) {
    let n = row.len();
    let mut x = 0;
    while x < n {
        // Skip dark stretches a chunk at a time (the max over a chunk vectorizes).
        while x + SKIP_CHUNK_PX <= n
            && row[x..x + SKIP_CHUNK_PX].iter().fold(0u8, |m, &p| m.max(p)) < bright
        {
            x += SKIP_CHUNK_PX;
        }
        while x < n && row[x] < bright {
            x += 1;
            if x % SKIP_CHUNK_PX == 0 {
                break;
            }
        }
        if x >= n || row[x] < bright {
            continue;
        }
        let a = x;
        while x < n && row[x] >= bright {
            x += 1;
        }
        run(a, x);
    }
}

#[cfg(test)]
mod tests;
