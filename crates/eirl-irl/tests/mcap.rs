//! MCAP round trips, truncated and corrupt files, invalid trajectories.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{GridMap, GridWorld};
use eirl_irl::{DemoStep, Demonstrations, Error, from_mcap_bytes, read_mcap, to_mcap_bytes, write_mcap};

fn demos() -> (GridWorld, Demonstrations) {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let mut d = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD", "DRRRRRRRDDDDDD"]).unwrap();
    d.trajectories[1].meta.seed = Some(7);
    d.trajectories[1].meta.operator = "sim-3".into();
    d.trajectories[1].steps[2].intended = Some(2);
    d.trajectories[1].steps[2].window = Some(1234);
    d.trajectories[1].steps[2].decoded = Some(4);
    d.trajectories[1].steps[3].wind_pushed = true;
    (world, d)
}

#[test]
fn round_trip_through_a_file() {
    let (world, d) = demos();
    let dir = std::env::temp_dir().join(format!("eirl-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("demos.mcap");
    write_mcap(&d, &path).unwrap();
    let back = read_mcap(&path).unwrap();
    assert_eq!(back, d);
    back.validate(&world).unwrap();
    // No temporary file left behind.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn truncated_files_are_errors() {
    let (_, d) = demos();
    let bytes = to_mcap_bytes(&d).unwrap();
    for cut in [0, 4, 8, 20, bytes.len() / 3, bytes.len() / 2, bytes.len() - 9, bytes.len() - 1] {
        let r = from_mcap_bytes(&bytes[..cut], "t.mcap");
        assert!(matches!(r, Err(Error::Mcap { .. })), "cut at {cut}: {r:?}");
    }
}

#[test]
fn corrupt_bytes_never_panic() {
    let (_, d) = demos();
    let bytes = to_mcap_bytes(&d).unwrap();
    let (mut errors, mut tries) = (0, 0);
    for i in 0..bytes.len() {
        tries += 1;
        let mut b = bytes.clone();
        b[i] ^= 0xA5;
        match from_mcap_bytes(&b, "c.mcap") {
            Err(Error::Mcap { .. }) => errors += 1,
            // A flipped byte in the summary section (indexes, statistics), which a linear read
            // does not use, is harmless: the file must then read back as exactly what was
            // written, never as other demonstrations.
            Ok(back) => assert_eq!(back, d, "byte {i} flipped: the file loaded with other content"),
            Err(other) => panic!("unexpected error kind {other:?}"),
        }
    }
    assert!(3 * errors > tries, "only {errors} of {tries} corruptions detected");
    assert!(matches!(from_mcap_bytes(b"not an mcap file at all", "x"), Err(Error::Mcap { .. })));
    assert!(matches!(read_mcap("/nonexistent/x.mcap"), Err(Error::Io { .. })));
}

#[test]
fn invalid_trajectories_name_the_step() {
    let (world, mut d) = demos();
    d.trajectories[1].steps[5] = DemoStep::new(d.trajectories[1].steps[5].s, 2, 63);
    let e = d.validate(&world).unwrap_err();
    assert!(matches!(e, Error::InvalidTrajectory { trajectory: 1, step: 5, .. }), "{e}");
    assert!(e.to_string().contains("probability 0"), "{e}");
    let (world, mut d) = demos();
    d.trajectories[0].steps[0].s = 3;
    assert!(matches!(d.validate(&world), Err(Error::InvalidTrajectory { trajectory: 0, step: 0, .. })));
    assert!(matches!(
        Demonstrations::from_actions(&world, &["RRX"]),
        Err(Error::BadActionLetter { index: 0, position: 2, letter: 'X' })
    ));
    // Walking into the hole at (2, 3) and on.
    let e = Demonstrations::from_actions(&world, &["RRRDDR"]).unwrap_err();
    assert!(matches!(e, Error::InvalidTrajectory { step: 5, .. }), "{e}");
}
