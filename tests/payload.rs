//! The on-board stack knows what it holds only from its F/T sensor: after the cut, the
//! bunch's mass is identified from the reading (the plant reports the tool's datasheet
//! payload alone), within 5 % of the truth.

use std::path::PathBuf;

use vinebench::closed_loop::ClosedLoop;
use vinebench::record::EachTick;
use vinebench::scenario::Scenario;

#[test]
fn the_held_bunch_mass_is_identified_from_the_ft_reading() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/clear_view.toml");
    for seed in [1, 2, 3] {
        let mut scenario = Scenario::load(&path).unwrap();
        scenario.meta.seed = seed;
        let truth_kg = scenario.scene.bunch[0].mass_kg;
        let mut sim = ClosedLoop::new(&scenario).unwrap();
        let mut identified = None;
        let mut watch = EachTick::new(|_, r| {
            if let Some(m) = r.held_mass_identified_kg {
                identified = Some(m);
            }
        });
        sim.run(&mut [&mut watch]).unwrap();
        let m = identified.unwrap_or_else(|| panic!("seed {seed}: nothing identified"));
        let error = (m - truth_kg).abs() / truth_kg;
        eprintln!(
            "seed {seed}: identified {m:.4} kg, true {truth_kg:.4} kg ({:.2} %)",
            error * 100.0
        );
        assert!(error < 0.05, "seed {seed}: {m} kg for {truth_kg} kg");
    }
}
