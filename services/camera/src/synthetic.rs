//! The synthetic camera: renders an 8-bit grayscale frame of the LED landmark (and any
//! distractor lights) as seen from the robot's true pose, straight into a caller's buffer.
//!
//! Model (docs/control.md §7): each source
//! projects through the shared camera model (keepsight-geometry, with distortion) to a
//! point-sampled Gaussian spot whose size and peak follow its distance ([`SpotModel`]);
//! signal + background get shot noise and Gaussian read noise (near spots with the exact
//! mean and variance of Poisson + Gaussian, see [`crate::noise`]), then are rounded and
//! clipped to 8 bits. Motion blur sums the spot over sub-poses along the unicycle's motion
//! during the exposure. Only windows around spots are computed; the rest of the frame is a
//! background fill from a precomputed table ([`BackgroundTable`]). Every frame's noise is
//! seeded from (scenario seed, frame seq), so a run is reproducible frame by frame.

use crate::error::CameraError;
use crate::image::check_gray_buffer;
use crate::noise::{BackgroundTable, FastNoise, NormalStream, PixelNoise};
use crate::spot::{Spot, SpotModel};
use keepsight_config::{Config, SyntheticCameraConfig};
use keepsight_geometry::unicycle::exact_arc;
use keepsight_geometry::{CameraIntrinsics, CameraPose, LED_COUNT, Landmark};
use keepsight_msgs::{FrameHeader, PixelFormat, PlantState, Pose2};
use nalgebra::Point3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Velocities of the robot during the exposure (for motion blur), robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotMotion {
    /// Forward velocity, m/s.
    pub v_mps: f64,
    /// Angular velocity, rad/s, counter-clockwise.
    pub omega_radps: f64,
}

/// What to render: the frame's identity and the robot's true state at mid-exposure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameRequest {
    /// Frame sequence number (also selects the frame's noise).
    pub seq: u64,
    /// Capture (mid-exposure) time, ns.
    pub capture_time_ns: u64,
    /// True robot pose at capture.
    pub pose: Pose2,
    /// Robot velocities during the exposure.
    pub motion: RobotMotion,
}

impl FrameRequest {
    /// The request for the frame `seq` captured at `capture_time_ns` while the plant is in
    /// `state` (its pose, and its velocities for motion blur). Lockstep frames use the
    /// state's own `seq` and `time_ns`; realtime frames a counter and the wall clock.
    pub fn of_state(state: &PlantState, seq: u64, capture_time_ns: u64) -> Self {
        FrameRequest {
            seq,
            capture_time_ns,
            pose: state.pose,
            motion: RobotMotion {
                v_mps: state.v_mps,
                omega_radps: state.omega_radps,
            },
        }
    }
}

/// Result of rendering one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderedFrame {
    /// Header for the frame (truth pose set, `publish_time_ns` = 0, `plant_state_seq` =
    /// `u64::MAX`; the wiring fills those).
    pub header: FrameHeader,
    /// True mid-exposure pixel of each LED, TL, TR, BR, BL; `None` when hidden, behind the
    /// camera or the camera is outside its emission cone. May lie outside the image.
    pub leds_px: [Option<[f64; 2]>; LED_COUNT],
    /// Number of distractor lights whose spot reaches the image.
    pub distractors_in_image: u32,
}

/// A pixel rectangle [x0, x1) x [y0, y1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Window {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Window {
    fn overlaps(&self, o: &Window) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    fn union(&self, o: &Window) -> Window {
        Window {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// Spots are evaluated out to this many sigmas (the rest is < 0.04 % of the flux).
const SPOT_RADIUS_SIGMAS: f64 = 4.0;
/// Largest distance between motion-blur sub-spots, pixels.
const BLUR_STEP_PX: f64 = 0.5;
/// Most motion-blur sub-poses per frame.
const MAX_BLUR_STEPS: usize = 64;

/// Renders synthetic frames. Holds the camera model, landmark, noise tables and scratch
/// buffers; construct once per run (the background table costs ~2 frames of sampling).
#[derive(Debug, Clone)]
pub struct SyntheticCamera {
    intrinsics: CameraIntrinsics,
    landmark: Landmark,
    settings: SyntheticCameraConfig,
    spot_model: SpotModel,
    noise: FastNoise,
    background: BackgroundTable,
    seed: u64,
    hidden: [bool; LED_COUNT],
    spots: Vec<Spot>,
    mean_dn: Vec<f64>,
    owned: Vec<u8>,
    /// The frame whose background is already in a buffer ([`SyntheticCamera::prepare_background`]).
    prepared: Option<Prepared>,
}

/// A background written ahead of its frame's capture.
#[derive(Debug, Clone)]
struct Prepared {
    /// The frame.
    seq: u64,
    /// Which buffer holds it (address, length and stride).
    buffer: (usize, usize, u32),
    /// The frame's random stream after the background.
    rng: StdRng,
}

impl Prepared {
    fn buffer_id(dst: &[u8], stride_bytes: u32) -> (usize, usize, u32) {
        (dst.as_ptr() as usize, dst.len(), stride_bytes)
    }
}

impl SyntheticCamera {
    /// A camera for `config` (camera intrinsics, `[camera.synthetic]`, the landmark and
    /// `scenario.seed`).
    pub fn new(config: &Config) -> Self {
        Self::from_parts(
            config.camera.intrinsics(),
            config.landmark(),
            config.camera.synthetic.clone(),
            config.scenario.seed,
        )
    }

    /// A camera from its parts.
    pub fn from_parts(
        intrinsics: CameraIntrinsics,
        landmark: Landmark,
        settings: SyntheticCameraConfig,
        seed: u64,
    ) -> Self {
        let mut table_rng = StdRng::seed_from_u64(mix_seed(seed, u64::MAX));
        let background = BackgroundTable::new(
            intrinsics.width_px,
            intrinsics.height_px,
            settings.background_dn,
            &PixelNoise::new(&settings),
            &mut table_rng,
        );
        let noise = FastNoise::new(&settings, &mut table_rng);
        let mut hidden = [false; LED_COUNT];
        for &i in &settings.hidden_leds {
            if let Some(h) = hidden.get_mut(i as usize) {
                *h = true;
            }
        }
        SyntheticCamera {
            intrinsics,
            landmark,
            spot_model: SpotModel::new(&settings),
            settings,
            noise,
            background,
            seed,
            hidden,
            spots: Vec::new(),
            mean_dn: Vec::new(),
            owned: Vec::new(),
            prepared: None,
        }
    }

    /// The camera model frames are rendered with.
    pub fn intrinsics(&self) -> &CameraIntrinsics {
        &self.intrinsics
    }

    /// The landmark rendered.
    pub fn landmark(&self) -> &Landmark {
        &self.landmark
    }

    /// Hides (or shows again) LED `index` (0 = TL .. 3 = BL), like `camera.synthetic.hidden_leds`.
    pub fn set_led_hidden(&mut self, index: usize, hidden: bool) {
        self.hidden[index] = hidden;
    }

    /// Renders the frame for `request` into `dst`, a Gray8 image of the configured size with
    /// rows `stride_bytes` apart (row padding is left untouched). Fails only if `dst` is too
    /// small.
    pub fn render_into(
        &mut self,
        request: &FrameRequest,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<RenderedFrame, CameraError> {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        check_gray_buffer(dst.len(), w, h, stride_bytes)?;
        let prepared = self.prepared.take();
        let mut rng = match prepared {
            Some(p)
                if p.seq == request.seq && p.buffer == Prepared::buffer_id(dst, stride_bytes) =>
            {
                p.rng
            }
            _ => self.fill_background(request.seq, dst, stride_bytes),
        };
        let mut stream = NormalStream::new(rng.random());

        let sub_poses = self.exposure_sub_poses(request);
        let mut spots = std::mem::take(&mut self.spots);
        spots.clear();
        let leds_px = self.led_spots(&request.pose, &sub_poses, &mut spots);
        let distractors_in_image = self.distractor_spots(&sub_poses, &mut spots);

        for (window, members) in self.merged_windows(&spots) {
            self.draw_window(&window, &members, &spots, dst, stride_bytes, &mut stream);
        }
        self.spots = spots;

        Ok(RenderedFrame {
            header: FrameHeader {
                seq: request.seq,
                capture_time_ns: request.capture_time_ns,
                publish_time_ns: 0,
                width_px: w,
                height_px: h,
                stride_bytes,
                pixel_format: PixelFormat::Gray8,
                truth: request.pose,
                truth_valid: true,
                plant_state_seq: u64::MAX,
            },
            leds_px,
            distractors_in_image,
        })
    }

    /// Fills `dst` with the background of frame `seq` ahead of its capture: the background
    /// does not depend on the robot's pose, so a camera on a period writes it while it waits
    /// and [`SyntheticCamera::render_into`] of frame `seq` into the same buffer then draws
    /// only what does (the LED spots). The frame is exactly the one rendered in one go.
    pub fn prepare_background(
        &mut self,
        seq: u64,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<(), CameraError> {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        check_gray_buffer(dst.len(), w, h, stride_bytes)?;
        let rng = self.fill_background(seq, dst, stride_bytes);
        self.prepared = Some(Prepared {
            seq,
            buffer: Prepared::buffer_id(dst, stride_bytes),
            rng,
        });
        Ok(())
    }

    /// Writes frame `seq`'s background into `dst`; returns the frame's random stream after
    /// it (the spots' noise comes next).
    fn fill_background(&self, seq: u64, dst: &mut [u8], stride_bytes: u32) -> StdRng {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        let mut rng = StdRng::seed_from_u64(mix_seed(self.seed, seq));
        self.background.fill(dst, w, h, stride_bytes, &mut rng);
        rng
    }

    /// The camera node's step: renders frame `seq` (captured at `capture_time_ns`) of the
    /// plant in `state` into `dst` (the loaned shared-memory slice, or any caller buffer of
    /// the configured size with rows `stride_bytes` apart) and returns its header with
    /// `plant_state_seq` set; `publish_time_ns` is left 0 for the wiring to stamp. The
    /// camera service and the in-process engine both call exactly this.
    pub fn step(
        &mut self,
        state: &PlantState,
        seq: u64,
        capture_time_ns: u64,
        dst: &mut [u8],
        stride_bytes: u32,
    ) -> Result<FrameHeader, CameraError> {
        let request = FrameRequest::of_state(state, seq, capture_time_ns);
        let rendered = self.render_into(&request, dst, stride_bytes)?;
        Ok(FrameHeader {
            plant_state_seq: state.seq,
            ..rendered.header
        })
    }

    /// Renders into a buffer the camera owns (stride = width) and returns it; for in-process
    /// use such as sweeps, where no shared-memory slice is loaned.
    pub fn render_owned(&mut self, request: &FrameRequest) -> (RenderedFrame, &[u8]) {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        let mut owned = std::mem::take(&mut self.owned);
        owned.resize(w as usize * h as usize, 0);
        let frame = self
            .render_into(request, &mut owned, w)
            .expect("owned buffer is sized for the frame");
        self.owned = owned;
        (frame, &self.owned)
    }

    /// Robot poses at which the exposure is sampled (one, the capture pose, without blur).
    fn exposure_sub_poses(&self, request: &FrameRequest) -> Vec<Pose2> {
        let RobotMotion { v_mps, omega_radps } = request.motion;
        let exposure_s = self.settings.exposure_ms * 1e-3;
        if !self.settings.motion_blur || exposure_s <= 0.0 || (v_mps == 0.0 && omega_radps == 0.0) {
            return vec![request.pose];
        }
        let at = |s: f64| exact_arc(&request.pose, v_mps, omega_radps, s);
        let (first, last) = (at(-exposure_s / 2.0), at(exposure_s / 2.0));
        let (a, b) = (
            project_leds(&self.intrinsics, &self.landmark, &first),
            project_leds(&self.intrinsics, &self.landmark, &last),
        );
        let travel_px = a
            .iter()
            .zip(&b)
            .filter_map(|(p, q)| Some((p.as_ref()?.0, q.as_ref()?.0)))
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f64::max);
        let steps = ((travel_px / BLUR_STEP_PX).ceil() as usize + 1).clamp(2, MAX_BLUR_STEPS);
        (0..steps)
            .map(|k| at(exposure_s * (k as f64 / (steps - 1) as f64 - 0.5)))
            .collect()
    }

    /// Adds the LED spots (flux split over the sub-poses) and returns the true pixels at the
    /// capture pose.
    fn led_spots(
        &self,
        pose: &Pose2,
        sub_poses: &[Pose2],
        spots: &mut Vec<Spot>,
    ) -> [Option<[f64; 2]>; LED_COUNT] {
        let share = 1.0 / sub_poses.len() as f64;
        for sub in sub_poses {
            for (i, led) in project_leds(&self.intrinsics, &self.landmark, sub)
                .into_iter()
                .enumerate()
            {
                if let (false, Some((px, dist))) = (self.hidden[i], led) {
                    spots.push(self.spot_model.spot(px[0], px[1], dist, share));
                }
            }
        }
        let mut truth = [None; LED_COUNT];
        for (i, led) in project_leds(&self.intrinsics, &self.landmark, pose)
            .into_iter()
            .enumerate()
        {
            truth[i] = led.filter(|_| !self.hidden[i]).map(|(px, _)| px);
        }
        truth
    }

    /// Adds the distractor spots; returns how many reach the image.
    fn distractor_spots(&self, sub_poses: &[Pose2], spots: &mut Vec<Spot>) -> u32 {
        let share = 1.0 / sub_poses.len() as f64;
        let mut in_image = 0;
        for d in &self.settings.distractors {
            let p_w = Point3::new(d.x, d.y, d.z);
            let mut seen = false;
            for sub in sub_poses {
                let cam = CameraPose::of_robot(sub);
                if let Some(px) = self.intrinsics.project_world_point(&cam, &p_w) {
                    let dist = (p_w - cam.centre_w).norm();
                    let spot =
                        self.spot_model
                            .spot(px[0], px[1], dist, share * d.relative_intensity);
                    seen |= self.window_of(&spot).is_some();
                    spots.push(spot);
                }
            }
            in_image += u32::from(seen);
        }
        in_image
    }

    /// The image window a spot affects, or `None` if it misses the image.
    fn window_of(&self, s: &Spot) -> Option<Window> {
        let r = SPOT_RADIUS_SIGMAS * s.sigma_px + 1.0;
        let (w, h) = (
            self.intrinsics.width_px as f64,
            self.intrinsics.height_px as f64,
        );
        let (x0, x1) = ((s.u_px - r).floor().max(0.0), (s.u_px + r).ceil().min(w));
        let (y0, y1) = ((s.v_px - r).floor().max(0.0), (s.v_px + r).ceil().min(h));
        (x0 < x1 && y0 < y1 && s.u_px.is_finite() && s.v_px.is_finite()).then_some(Window {
            x0: x0 as usize,
            y0: y0 as usize,
            x1: x1 as usize,
            y1: y1 as usize,
        })
    }

    /// Disjoint windows covering every spot, each with the spots it contains, so no pixel
    /// gets noise twice.
    fn merged_windows(&self, spots: &[Spot]) -> Vec<(Window, Vec<usize>)> {
        let mut windows: Vec<(Window, Vec<usize>)> = Vec::new();
        for (i, s) in spots.iter().enumerate() {
            let Some(mut win) = self.window_of(s) else {
                continue;
            };
            let mut members = vec![i];
            // Absorb every window that overlaps, until none does.
            while let Some(k) = windows.iter().position(|(o, _)| o.overlaps(&win)) {
                let (o, m) = windows.swap_remove(k);
                win = win.union(&o);
                members.extend(m);
            }
            windows.push((win, members));
        }
        windows
    }

    /// Computes the expected value of every pixel of `window` and writes a noisy sample.
    fn draw_window(
        &mut self,
        window: &Window,
        members: &[usize],
        spots: &[Spot],
        dst: &mut [u8],
        stride_bytes: u32,
        stream: &mut NormalStream,
    ) {
        let (ww, wh) = (window.x1 - window.x0, window.y1 - window.y0);
        self.mean_dn.clear();
        self.mean_dn.resize(ww * wh, self.settings.background_dn);
        let mut gx = vec![0.0; ww];
        let mut gy = vec![0.0; wh];
        for &k in members {
            let s = &spots[k];
            let inv = -0.5 / (s.sigma_px * s.sigma_px);
            for (j, g) in gx.iter_mut().enumerate() {
                let dx = (window.x0 + j) as f64 - s.u_px;
                *g = (dx * dx * inv).exp();
            }
            for (i, g) in gy.iter_mut().enumerate() {
                let dy = (window.y0 + i) as f64 - s.v_px;
                *g = s.peak_dn * (dy * dy * inv).exp();
            }
            for (row, &gyi) in self.mean_dn.chunks_exact_mut(ww).zip(&gy) {
                for (m, &gxj) in row.iter_mut().zip(&gx) {
                    *m += gyi * gxj;
                }
            }
        }
        for (i, row) in self.mean_dn.chunks_exact(ww).enumerate() {
            let start = (window.y0 + i) * stride_bytes as usize + window.x0;
            self.noise.fill(row, &mut dst[start..start + ww], stream);
        }
    }
}

/// Each LED's pixel and distance from the camera for a robot at `pose`; `None` when the LED
/// is behind the camera or the camera is outside its emission cone.
fn project_leds(
    intrinsics: &CameraIntrinsics,
    landmark: &Landmark,
    pose: &Pose2,
) -> [Option<([f64; 2], f64)>; LED_COUNT] {
    let cam = CameraPose::of_robot(pose);
    landmark.led_points_w().map(|led| {
        if !landmark.emits_towards(&led, &cam.centre_w) {
            return None;
        }
        let px = intrinsics.project_world_point(&cam, &led)?;
        Some((px, (led - cam.centre_w).norm()))
    })
}

/// Mixes the scenario seed and a stream number into one RNG seed (SplitMix64 finaliser).
fn mix_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests;
