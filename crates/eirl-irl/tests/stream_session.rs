//! Streamed sessions as MCAP (issue 12): the EEG on `/eirl/eeg`, the decisions on
//! `/eirl/decision`, the trials on the demonstration channels — a round trip through a file, the
//! trials readable by `read_mcap`, messages in log-time order, and bad sessions refused whole.

use std::collections::BTreeMap;

use eirl_gridworld::{GridMap, GridWorld};
use eirl_irl::{
    DECISION_TOPIC, DecisionRecord, Demonstrations, EEG_TOPIC, Error, StreamSession, read_mcap,
    read_session_mcap, session_from_mcap_bytes, session_to_mcap_bytes, write_session_mcap,
};

fn session() -> (GridWorld, StreamSession) {
    let world = GridWorld::deterministic(GridMap::builtin("4x4").expect("builtin")).expect("world");
    let mut demos = Demonstrations::from_actions(&world, &["RRDDDR"]).expect("a path");
    let eeg: Vec<f32> = (0..1000).map(|i| ((i * 37) % 101) as f32 - 50.5).collect();
    let decisions: Vec<DecisionRecord> = (0..12)
        .map(|i| DecisionRecord {
            index: i,
            end: 256 + 64 * i,
            window_class: (i % 4) as usize,
            logits: vec![0.25 * i as f32, -1.0, 2.5, 1e-3],
            command: (i % 2 == 1).then_some(2),
            decode_us: 20.5 + i as f64,
            latency_us: (i > 3).then_some(150.0),
        })
        .collect();
    for (t, step) in demos.trajectories[0].steps.iter_mut().enumerate() {
        step.window = Some(2 * t as u64 + 1);
        step.decoded = Some(2);
    }
    let meta = BTreeMap::from([("source".to_string(), "replay:Z001.txt".to_string())]);
    (world, StreamSession { demos, rate: 173.61, eeg, decisions, meta })
}

#[test]
fn round_trip_through_a_file_and_the_trials_read_as_demonstrations() {
    let (world, s) = session();
    let dir = std::env::temp_dir().join(format!("eirl-session-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("session.mcap");
    write_session_mcap(&s, &path).expect("writes");
    let back = read_session_mcap(&path).expect("reads");
    assert_eq!(back, s);
    let demos = read_mcap(&path).expect("the trials read as a demonstration set");
    assert_eq!(demos, s.demos);
    demos.validate(&world).expect("valid on the map");
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 1, "no temporary file left");
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn messages_are_in_log_time_order_with_sample_times() {
    let (_, s) = session();
    let bytes = session_to_mcap_bytes(&s).expect("bytes");
    let mut topics = BTreeMap::new();
    let mut last = 0;
    let (mut eeg, mut decisions) = (0, 0);
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        topics.insert(m.channel.topic.clone(), ());
        assert!(m.log_time >= last, "log times never go back");
        last = m.log_time;
        if m.channel.topic == EEG_TOPIC {
            let expected = (eeg as f64 / 173.61 * 1e9).round() as u64;
            assert_eq!(m.log_time, expected, "sample {eeg} at its stream time");
            eeg += 1;
        } else if m.channel.topic == DECISION_TOPIC {
            let expected = ((256 + 64 * decisions) as f64 / 173.61 * 1e9).round() as u64;
            assert_eq!(m.log_time, expected);
            decisions += 1;
        }
    }
    assert_eq!((eeg, decisions), (1000, 12));
    assert_eq!(topics.len(), 4, "{topics:?}");
}

/// A change that makes a session invalid.
type Spoil = Box<dyn Fn(&mut StreamSession)>;

#[test]
fn bad_sessions_are_refused_and_write_nothing() {
    let dir = std::env::temp_dir().join(format!("eirl-session-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("bad.mcap");
    let cases: Vec<(&str, Spoil)> = vec![
        ("sampling rate", Box::new(|s| s.rate = 0.0)),
        ("sampling rate", Box::new(|s| s.rate = f64::NAN)),
        ("eeg sample 7 is not finite", Box::new(|s| s.eeg[7] = f32::NAN)),
        ("non-finite logit", Box::new(|s| s.decisions[3].logits[0] = f32::INFINITY)),
        ("past the eeg", Box::new(|s| s.decisions[11].end = 5000)),
        ("numbered", Box::new(|s| s.decisions[2].index = 9)),
        ("names no decision with a command", Box::new(|s| s.demos.trajectories[0].steps[0].window = Some(0))),
        ("names no decision with a command", Box::new(|s| s.demos.trajectories[0].steps[0].window = None)),
    ];
    for (want, spoil) in cases {
        let (_, mut s) = session();
        spoil(&mut s);
        let e = write_session_mcap(&s, &path).expect_err(want);
        assert!(matches!(e, Error::Mcap { .. }) && e.to_string().contains(want), "{e}");
        assert!(!path.exists() && std::fs::read_dir(&dir).expect("dir").count() == 0, "nothing written");
    }
    // A demonstration file without the stream channels is not a session.
    let (_, s) = session();
    let plain = eirl_irl::to_mcap_bytes(&s.demos).expect("bytes");
    let e = session_from_mcap_bytes(&plain, "plain.mcap").expect_err("no rate");
    assert!(e.to_string().contains("eirl.stream"), "{e}");
    // Truncations are errors, never panics.
    let bytes = session_to_mcap_bytes(&s).expect("bytes");
    for cut in [0, 8, bytes.len() / 3, bytes.len() - 1] {
        assert!(session_from_mcap_bytes(&bytes[..cut], "cut.mcap").is_err(), "cut at {cut}");
    }
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn corrupt_bytes_are_errors_never_panics() {
    let (_, s) = session();
    let bytes = session_to_mcap_bytes(&s).expect("bytes");
    let mut state = 99u64;
    for _ in 0..300 {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut b = bytes.clone();
        let at = (state >> 33) as usize % b.len();
        b[at] ^= 1 << ((state >> 20) % 8);
        // Either a valid session (a flipped bit the format tolerates) or an error.
        if let Ok(back) = session_from_mcap_bytes(&b, "flipped.mcap") {
            back.check("flipped.mcap").expect("what parses passes the check");
        }
    }
}
