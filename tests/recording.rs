//! A run's Rerun recording is written whole (no partial file left), and Rerun's own
//! decoder (the `rerun` CLI of the crate's version, PyPI rerun-sdk==0.36.3) verifies it
//! and finds the entities and timelines the recorder documents.

use std::path::PathBuf;
use std::process::Command;

use vinebench::closed_loop::ClosedLoop;
use vinebench::record::EachTick;
use vinebench::recorder::Recorder;
use vinebench::scenario::Scenario;

#[path = "support/external.rs"]
mod external;

fn rerun_cli() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("VINEBENCH_RERUN") {
        return Some(PathBuf::from(p));
    }
    Command::new("rerun")
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|_| PathBuf::from("rerun"))
}

/// `clear_view`, its loop and a recorder writing to `<temp>/<dir>/clear_view.rrd`.
fn clear_view_recording(dir: &str) -> (Scenario, PathBuf, PathBuf, ClosedLoop, Recorder) {
    let scenario = Scenario::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/clear_view.toml"),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("{dir}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("clear_view.rrd");
    let sim = ClosedLoop::new(&scenario).unwrap();
    let rec = Recorder::create(&path, &sim.truth(), &scenario.recording).unwrap();
    (scenario, dir, path, sim, rec)
}

#[test]
fn the_recording_is_complete_and_rerun_reads_it() {
    let (_, dir, path, mut sim, mut rec) = clear_view_recording("vinebench-rec");
    let mut ok = true;
    let mut logging = EachTick::new(|run, r| ok &= rec.log_tick(&run.truth, r).is_ok());
    sim.run(&mut [&mut logging]).unwrap();
    assert!(ok, "logging failed");
    assert!(
        !path.exists(),
        "nothing at the final path before the recording is finished"
    );
    rec.finish().unwrap();
    assert!(path.exists() && !path.with_extension("rrd.partial").exists());
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size > 10_000, "recording of {size} bytes");

    let Some(cli) = rerun_cli() else {
        external::missing(
            "the rerun CLI",
            "pip install rerun-sdk==0.36.3; on the PATH or in VINEBENCH_RERUN",
        );
        return;
    };
    let verify = Command::new(&cli)
        .args(["rrd", "verify"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "rerun rrd verify: {}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    // -vv prints the tables, whose columns name the timelines.
    let print = Command::new(&cli)
        .args(["rrd", "print", "-vv"])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&print.stdout).to_string()
        + &String::from_utf8_lossy(&print.stderr);
    assert!(print.status.success(), "rerun rrd print failed: {text}");
    for needle in [
        "sim_time",
        "tick",
        "world/tcp",
        "world/tcp_path/0",
        "world/tcp_target",
        "world/robot/",
        "world/bunch/0/berries",
        "world/wrist_camera/image/depth",
        "world/wrist_camera/image/segmentation",
        "world/wrist_camera/image/colour",
        "world/head_camera/image",
        "plots/tcp_speed/A",
        "plots/wrench/fx",
        "plots/mode",
        "events",
    ] {
        assert!(text.contains(needle), "`{needle}` not in the recording");
    }
    // The blueprint: its views and containers are in the file, and -vvv shows their
    // names.
    for needle in [
        "/viewport",
        "ViewBlueprint:display_name",
        "ContainerBlueprint",
    ] {
        assert!(
            text.contains(needle),
            "blueprint `{needle}` not in the recording"
        );
    }
    let print = Command::new(&cli)
        .args(["rrd", "print", "-vvv"])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&print.stdout);
    for view in [
        "scene",
        "wrist camera",
        "head camera",
        "TCP linear speed",
        "operator offset",
        "F/T force at the TCP",
        "events",
    ] {
        assert!(text.contains(view), "view `{view}` not in the blueprint");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// What a viewer shows at every geometry frame is where the run put the frames: the TCP
/// and each robot link (logged in columns, only when they moved), read back with
/// Rerun's decoder, latest-at each frame, equal the live poses in f32.
#[test]
fn the_recorded_frames_are_where_the_run_put_them() {
    let (scenario, dir, path, mut sim, mut rec) = clear_view_recording("vinebench-rec-poses");
    let links: Vec<String> = sim.truth().link_names().map(str::to_owned).collect();
    let f32s = |x: &nalgebra::Isometry3<f64>| {
        let (t, q) = (x.translation.vector, x.rotation.coords);
        (
            [t.x as f32, t.y as f32, t.z as f32],
            [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
        )
    };
    // Live poses by tick: the TCP, then each link.
    let mut live: Vec<Vec<vinebench::rrd_read::LoggedPose>> = Vec::new();
    let mut logging = EachTick::new(|run, r| {
        rec.log_tick(&run.truth, r).unwrap();
        let mut tick = vec![f32s(&r.tcp_w)];
        tick.extend(
            links
                .iter()
                .map(|l| f32s(&run.truth.frame_pose(l).unwrap())),
        );
        live.push(tick);
    });
    sim.run(&mut [&mut logging]).unwrap();
    rec.finish().unwrap();
    let stride = scenario.recording.geometry_stride(scenario.scene.tick_s()) as usize;
    let entities = std::iter::once("/world/tcp".to_string())
        .chain(links.iter().map(|l| format!("/world/robot/{l}")));
    let mut moved_links = 0;
    for (k, entity) in entities.enumerate() {
        let recorded = vinebench::rrd_read::poses(&path, &entity).unwrap();
        assert!(!recorded.is_empty(), "{entity} is not in the recording");
        if k > 0 && recorded.len() > 1 {
            moved_links += 1;
        }
        for (tick, poses) in live.iter().enumerate().step_by(stride) {
            let shown = recorded.range(..=tick as i64).next_back().map(|(_, p)| *p);
            assert_eq!(shown, Some(poses[k]), "{entity} at tick {tick}");
        }
    }
    assert!(
        moved_links >= 7,
        "the arm's links move: {moved_links} logged more than once"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A bunch out of reach is in the recording with its numbers: the event text read back
/// with Rerun's decoder names the pose, where it is, how close the arm came and the
/// joint at its limit.
#[test]
fn an_out_of_reach_bunch_is_recorded_with_its_numbers() {
    let scenario = Scenario::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/out_of_reach.toml"),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("vinebench-rec-reach-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out_of_reach.rrd");
    let mut sim = ClosedLoop::new(&scenario).unwrap();
    let mut rec = Recorder::create(&path, &sim.truth(), &scenario.recording).unwrap();
    let mut ok = true;
    let mut logging = EachTick::new(|run, r| ok &= rec.log_tick(&run.truth, r).is_ok());
    sim.run(&mut [&mut logging]).unwrap();
    assert!(ok, "logging failed");
    rec.finish().unwrap();
    let events = vinebench::rrd_read::event_texts(&path).unwrap();
    let given_up = events
        .iter()
        .find(|(_, text)| text.starts_with("bunch 0 given up: out of reach: the arm cannot reach"))
        .unwrap_or_else(|| panic!("no out-of-reach event in {events:?}"));
    for needle in [
        " m in the base frame",
        "came within 0.",
        " deg of it",
        "at its lower limit (",
    ] {
        assert!(
            given_up.1.contains(needle),
            "{needle:?} not in {:?}",
            given_up.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
