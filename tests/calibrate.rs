//! `keepsight calibrate` through the real binary: a folder of rendered chessboard views gives
//! a `[camera]` fragment that `keepsight check` accepts as a config; bad input (no board, an
//! empty folder, a missing device, a bad board, a square size OpenCV cannot use, an image
//! announcing too many pixels) exits 2 with one line naming it; `--out` is checked before
//! calibrating and never replaces a file calibrate did not write without `--force`, nor a
//! config holding more than the `[camera]` fragment.

use keepsight_calib::Board;
use keepsight_calib::render::{Look, render, spread_poses};
use keepsight_e2e::Sandbox;
use keepsight_geometry::CameraIntrinsics;
use std::path::Path;

/// Writes `count` rendered views of a 9x6 board as binary PGM files (no codec needed).
fn write_views(dir: &Path, count: usize) {
    let k = CameraIntrinsics {
        width_px: 640,
        height_px: 480,
        fx_px: 560.0,
        fy_px: 560.0,
        cx_px: 322.0,
        cy_px: 238.0,
        distortion: [-0.2, 0.05, 0.0, 0.0, 0.0],
    };
    let board = Board::parse("9x6", 30.0).unwrap();
    for (i, pose) in spread_poses(&k, &board, count, 5).iter().enumerate() {
        let img = render(&k, &board, pose, &Look::default(), i as u64);
        let mut pgm = b"P5\n640 480\n255\n".to_vec();
        pgm.extend_from_slice(&img);
        std::fs::write(dir.join(format!("v{i:02}.pgm")), pgm).unwrap();
    }
}

fn calibrate(sb: &Sandbox, args: &[&str]) -> std::process::Output {
    sb.keepsight().arg("calibrate").args(args).output().unwrap()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_folder_of_views_gives_a_fragment_check_accepts() {
    let sb = Sandbox::new();
    let dir = tempfile::tempdir().unwrap();
    write_views(dir.path(), 8);
    let frag = sb.out.path().join("camera.toml");
    let out = calibrate(
        &sb,
        &[
            "--images",
            dir.path().to_str().unwrap(),
            "--board",
            "9x6",
            "--square-mm",
            "30",
            "--out",
            frag.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("8 views"), "{}", stderr(&out));
    let text = std::fs::read_to_string(&frag).unwrap();
    for want in [
        "# RMS reprojection error:",
        "# views used: 8 of 8",
        "fx_px = 5",
        "distortion = [-0.1",
    ] {
        assert!(text.contains(want), "{want} missing in\n{text}");
    }
    let check = sb.keepsight().arg("check").arg(&frag).output().unwrap();
    assert!(check.status.success(), "{}", stderr(&check));
    assert!(String::from_utf8_lossy(&check.stdout).contains("cx_px = 32"));
}

#[test]
fn bad_input_exits_2_with_one_line() {
    let sb = Sandbox::new();
    let empty = tempfile::tempdir().unwrap();
    let blank = tempfile::tempdir().unwrap();
    let mut pgm = b"P5\n64 48\n255\n".to_vec();
    pgm.extend_from_slice(&[100u8; 64 * 48]);
    std::fs::write(blank.path().join("a.pgm"), pgm).unwrap();
    let e = empty.path().display().to_string();
    let b = blank.path().display().to_string();
    for (args, want) in [
        (
            vec!["--images", &e, "--board", "9x6", "--square-mm", "30"],
            format!("{e}: --images: holds no image files"),
        ),
        (
            vec!["--images", &b, "--board", "9x6", "--square-mm", "30"],
            format!("{b}: --board: no 9x6 chessboard"),
        ),
        (
            vec!["--images", &b, "--board", "9by6", "--square-mm", "30"],
            "--board: \"9by6\"".to_owned(),
        ),
        (
            vec!["--images", &b, "--board", "9x6", "--square-mm=-3"],
            "--square-mm: must be".to_owned(),
        ),
        (
            vec![
                "--device",
                "/dev/video-keepsight-none",
                "--board",
                "9x6",
                "--square-mm",
                "30",
            ],
            "/dev/video-keepsight-none: --device: cannot open it".to_owned(),
        ),
    ] {
        let out = calibrate(&sb, &args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let err = stderr(&out);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with(&want), "{args:?}: {err}");
    }
}

/// `calibrate --images DIR --board 9x6 --square-mm 30 --out OUT ARGS...`.
fn calibrate_to(sb: &Sandbox, dir: &Path, out: &Path, args: &[&str]) -> std::process::Output {
    let mut all = vec![
        "--images",
        dir.to_str().unwrap(),
        "--board",
        "9x6",
        "--square-mm",
        "30",
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    calibrate(sb, &all)
}

/// Exit code 2 with one line that starts with `want`.
fn assert_refused(out: &std::process::Output, code: i32, want: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with(want), "want {want:?}, got: {err}");
}

/// No `.NAME.keepsight-tmp` (nor anything else new) next to `out`.
fn assert_no_temporary_file(out: &Path) {
    let names: Vec<String> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".keepsight-tmp"))
        .collect();
    assert!(names.is_empty(), "{names:?}");
}

#[test]
fn an_existing_file_is_replaced_only_when_calibrate_wrote_it_or_with_force() {
    let sb = Sandbox::new();
    let views = tempfile::tempdir().unwrap();
    write_views(views.path(), 8);
    let frag = sb.out.path().join("camera.toml");
    let notes = "my notes on the camera, not a fragment\n";
    std::fs::write(&frag, notes).unwrap();
    let out = calibrate_to(&sb, views.path(), &frag, &[]);
    assert_refused(
        &out,
        2,
        &format!(
            "{}: --out: exists and was not written by keepsight calibrate; pass --force",
            frag.display()
        ),
    );
    assert_eq!(std::fs::read_to_string(&frag).unwrap(), notes);
    assert_no_temporary_file(&frag);

    let forced = calibrate_to(&sb, views.path(), &frag, &["--force"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
    let first = std::fs::read_to_string(&frag).unwrap();
    assert!(first.contains("fx_px = 5"), "{first}");
    // Its own fragment is calibrate's to replace.
    let again = calibrate_to(&sb, views.path(), &frag, &[]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert_no_temporary_file(&frag);
}

#[test]
fn a_config_with_more_than_the_camera_table_is_never_replaced() {
    let sb = Sandbox::new();
    let views = tempfile::tempdir().unwrap();
    write_views(views.path(), 8);
    let config = sb.out.path().join("real-robot.toml");
    let original =
        std::fs::read(keepsight_e2e::workspace().join("configs/real-robot.toml")).unwrap();
    std::fs::write(&config, &original).unwrap();
    for args in [&[][..], &["--force"][..]] {
        let out = calibrate_to(&sb, views.path(), &config, args);
        assert_refused(
            &out,
            2,
            &format!(
                "{}: --out: is a config with more than the [camera] fragment (",
                config.display()
            ),
        );
        let err = stderr(&out);
        assert!(
            err.contains("[controller]") && err.contains("camera.backend"),
            "{err}"
        );
        assert_eq!(std::fs::read(&config).unwrap(), original, "{args:?}");
        assert_no_temporary_file(&config);
    }
}

#[test]
fn out_is_checked_before_any_view_is_searched() {
    let sb = Sandbox::new();
    // Views without a board: calibrating would fail on them ("no 9x6 chessboard"), so an
    // error naming --out shows that --out was checked first.
    let blank = tempfile::tempdir().unwrap();
    let mut pgm = b"P5\n64 48\n255\n".to_vec();
    pgm.extend_from_slice(&[100u8; 64 * 48]);
    std::fs::write(blank.path().join("a.pgm"), pgm).unwrap();
    let foreign = sb.out.path().join("notes.toml");
    std::fs::write(&foreign, "not calibrate's\n").unwrap();
    let out = calibrate_to(&sb, blank.path(), &foreign, &[]);
    assert_refused(&out, 2, &format!("{}: --out: exists", foreign.display()));

    let missing = sb.out.path().join("no-such-dir/camera.toml");
    let out = calibrate_to(&sb, blank.path(), &missing, &[]);
    assert_refused(
        &out,
        1,
        &format!("keepsight: {}: --out: cannot write: ", missing.display()),
    );

    // The same for a live camera: --out is refused before the device is opened.
    let out = calibrate(
        &sb,
        &[
            "--device",
            "/dev/video-keepsight-none",
            "--board",
            "9x6",
            "--square-mm",
            "30",
            "--out",
            foreign.to_str().unwrap(),
        ],
    );
    assert_refused(&out, 2, &format!("{}: --out: exists", foreign.display()));
    assert_eq!(
        std::fs::read_to_string(&foreign).unwrap(),
        "not calibrate's\n"
    );
}

/// A baseline JPEG whose header announces `width` x `height` pixels (a 16x16 image with its
/// frame header rewritten): a decoder that believes it allocates and fills the whole image.
fn jpeg_announcing(width: u16, height: u16) -> Vec<u8> {
    let mut jpeg = Vec::new();
    jpeg_encoder::Encoder::new(&mut jpeg, 90)
        .encode(&[128u8; 16 * 16], 16, 16, jpeg_encoder::ColorType::Luma)
        .unwrap();
    let sof = jpeg
        .windows(2)
        .position(|w| w == [0xFF, 0xC0])
        .expect("baseline frame header");
    // FF C0, length (2), precision (1), height (2), width (2).
    jpeg[sof + 5..sof + 7].copy_from_slice(&height.to_be_bytes());
    jpeg[sof + 7..sof + 9].copy_from_slice(&width.to_be_bytes());
    jpeg
}

/// Runs `cmd` to its end; (exit code, stderr, peak resident memory in KiB).
// The child is reaped by wait4 (for its rusage), which clippy cannot see.
#[allow(clippy::zombie_processes)]
fn run_measured(cmd: &mut std::process::Command) -> (Option<i32>, String, i64) {
    use std::io::Read;
    let mut child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid; wait4 reaps exactly this child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32);
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    (code, err, usage.ru_maxrss)
}

#[test]
fn an_image_announcing_too_many_pixels_is_refused_before_it_is_decoded() {
    let sb = Sandbox::new();
    let views = tempfile::tempdir().unwrap();
    write_views(views.path(), 5);
    // 20000 x 20000 px: 400 MB as grayscale once decoded.
    let huge = views.path().join("z-huge.jpg");
    std::fs::write(&huge, jpeg_announcing(20_000, 20_000)).unwrap();
    let (code, err, peak_kib) = run_measured(sb.keepsight().args([
        "calibrate",
        "--images",
        views.path().to_str().unwrap(),
        "--board",
        "9x6",
        "--square-mm",
        "30",
    ]));
    eprintln!("refused with a peak RSS of {peak_kib} KiB");
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with(&format!(
            "{}: --images: this image is 20000x20000 px, more than calibrate reads (40 Mpx",
            huge.display()
        )),
        "{err}"
    );
    assert!(
        peak_kib < 200 * 1024,
        "peak RSS {peak_kib} KiB: the image was decoded"
    );
}

#[test]
fn square_sizes_opencv_cannot_use_exit_2_and_the_bounds_calibrate() {
    let sb = Sandbox::new();
    let views = tempfile::tempdir().unwrap();
    write_views(views.path(), 8);
    let dir = views.path().to_str().unwrap();
    for square in ["1e-300", "-3", "NaN", "0", "0.05", "1e9", "inf"] {
        let out = calibrate(
            &sb,
            &["--images", dir, "--board", "9x6", "--square-mm", square],
        );
        assert_refused(&out, 2, "--square-mm: must be within [0.1, 1000] mm, got ");
    }
    // Every size accepted is one OpenCV calibrates with.
    for square in ["0.1", "1000"] {
        let out = calibrate(
            &sb,
            &["--images", dir, "--board", "9x6", "--square-mm", square],
        );
        assert!(out.status.success(), "{square}: {}", stderr(&out));
    }
}

#[test]
fn a_negative_board_count_is_one_line_not_a_flag() {
    let sb = Sandbox::new();
    let views = tempfile::tempdir().unwrap();
    let out = calibrate(
        &sb,
        &[
            "--images",
            views.path().to_str().unwrap(),
            "--board",
            "-3x5",
            "--square-mm",
            "25",
        ],
    );
    assert_refused(
        &out,
        2,
        "--board: \"-3x5\": the counts of inner corners are positive whole numbers",
    );
}
