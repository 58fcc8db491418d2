//! Demonstration sets as MCAP files (docs/method.md §8): one channel `/eirl/episode` of episode
//! metadata and one channel `/eirl/step` of step messages, both JSON with a JSON Schema, in
//! zstd-compressed chunks with CRCs — readable by Foxglove and the Python `mcap` package.
//!
//! Each episode message comes before its steps; `log_time` counts messages in nanoseconds (the
//! files hold no wall-clock time). Files are written to a temporary sibling and renamed into
//! place. A truncated, corrupt or foreign file is an [`Error::Mcap`], never a panic.

use crate::demonstrations::{DemoStep, Demonstrations, Trajectory, TrajectoryMeta};
use crate::error::{Error, Result};
use eirl_gridworld::limits;
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Cursor, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Topic of the episode messages.
pub const EPISODE_TOPIC: &str = "/eirl/episode";
/// Topic of the step messages.
pub const STEP_TOPIC: &str = "/eirl/step";

const EPISODE_SCHEMA: &str = r#"{"title":"eirl.Episode","type":"object","properties":{"episode":{"type":"integer","minimum":0},"operator":{"type":"string"},"trial":{"type":"integer","minimum":0},"wind":{"type":"number"},"seed":{"type":"integer","minimum":0},"n_steps":{"type":"integer","minimum":0}},"required":["episode","operator","trial","wind","n_steps"]}"#;
const STEP_SCHEMA: &str = r#"{"title":"eirl.Step","type":"object","properties":{"episode":{"type":"integer","minimum":0},"t":{"type":"integer","minimum":0},"s":{"type":"integer","minimum":0},"a":{"type":"integer","minimum":0,"maximum":3},"s_next":{"type":"integer","minimum":0},"intended":{"type":"integer","minimum":0,"maximum":3},"window":{"type":"integer","minimum":0},"decoded":{"type":"integer","minimum":0},"votes":{"type":"integer","minimum":1},"wind_pushed":{"type":"boolean"}},"required":["episode","t","s","a","s_next","wind_pushed"]}"#;

#[derive(Serialize, Deserialize)]
struct EpisodeMsg {
    episode: usize,
    #[serde(flatten)]
    meta: TrajectoryMeta,
    n_steps: usize,
}

#[derive(Serialize, Deserialize)]
struct StepMsg {
    episode: usize,
    t: usize,
    #[serde(flatten)]
    step: DemoStep,
}

fn mcap_err(path: &str, why: impl std::fmt::Display) -> Error {
    Error::Mcap { path: path.to_owned(), why: why.to_string() }
}

/// The MCAP bytes of a demonstration set.
///
/// # Errors
/// [`Error::Mcap`] if the writer fails (it does not for in-memory output in practice).
pub fn to_mcap_bytes(demos: &Demonstrations) -> Result<Vec<u8>> {
    let e = |why: mcap::McapError| mcap_err("<bytes>", why);
    let mut writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .library(concat!("eirl-irl ", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))
        .map_err(e)?;
    let episode_schema =
        writer.add_schema("eirl.Episode", "jsonschema", EPISODE_SCHEMA.as_bytes()).map_err(e)?;
    let step_schema = writer.add_schema("eirl.Step", "jsonschema", STEP_SCHEMA.as_bytes()).map_err(e)?;
    let none = BTreeMap::new();
    let episode_channel = writer.add_channel(episode_schema, EPISODE_TOPIC, "json", &none).map_err(e)?;
    let step_channel = writer.add_channel(step_schema, STEP_TOPIC, "json", &none).map_err(e)?;
    // Every message gets the next log time; each channel counts its own sequence numbers.
    let mut time = 0u64;
    let mut seq: BTreeMap<u16, u32> = BTreeMap::new();
    let mut write = |writer: &mut mcap::Writer<Cursor<Vec<u8>>>,
                     channel_id: u16,
                     json: serde_json::Result<Vec<u8>>| {
        let data = json.map_err(|x| mcap_err("<bytes>", x))?;
        let sequence = seq.entry(channel_id).or_insert(0);
        let header = MessageHeader { channel_id, sequence: *sequence, log_time: time, publish_time: time };
        *sequence = sequence.wrapping_add(1);
        time += 1;
        writer.write_to_known_channel(&header, &data).map_err(e)
    };
    for (episode, traj) in demos.trajectories.iter().enumerate() {
        let msg = EpisodeMsg { episode, meta: traj.meta.clone(), n_steps: traj.steps.len() };
        write(&mut writer, episode_channel, serde_json::to_vec(&msg))?;
        for (t, step) in traj.steps.iter().enumerate() {
            write(&mut writer, step_channel, serde_json::to_vec(&StepMsg { episode, t, step: *step }))?;
        }
    }
    writer.finish().map_err(e)?;
    Ok(writer.into_inner().into_inner())
}

/// Parses the MCAP bytes of a demonstration set; `path` names the source in errors.
///
/// # Errors
/// [`Error::Mcap`] for a truncated, corrupt or foreign file (bad magic, CRC mismatch, a
/// message that is not our JSON, episodes or steps missing or out of order).
pub fn from_mcap_bytes(bytes: &[u8], path: &str) -> Result<Demonstrations> {
    // The mcap reader reports malformed input as errors; the guard turns any panic it might
    // still raise on hostile bytes into an error as well.
    match std::panic::catch_unwind(|| parse(bytes, path)) {
        Ok(r) => r,
        Err(_) => Err(mcap_err(path, "the mcap reader failed on malformed input")),
    }
}

/// The largest decompressed size accepted per compressed byte of a chunk (zstd reaches about 10×
/// on our JSON; a larger claim is a corrupt header that would otherwise allocate without bound).
const MAX_CHUNK_RATIO: usize = 100;

/// The records of an MCAP file, chunks decompressed and CRC-checked, no record longer than
/// `MAX_CHUNK_RATIO ×` the file (+ 1 MiB), so a corrupt length cannot allocate without bound.
fn records<'b>(bytes: &'b [u8], path: &str) -> Result<Vec<mcap::records::Record<'static>>> {
    let limit = bytes.len().saturating_mul(MAX_CHUNK_RATIO).saturating_add(1 << 20);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_validate_chunk_crcs(true),
    );
    let mut rest: &'b [u8] = bytes;
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|x| mcap_err(path, x))? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let len = need.min(rest.len());
                reader.insert(len).copy_from_slice(&rest[..len]);
                reader.notify_read(len);
                rest = &rest[len..];
            }
            mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                out.push(mcap::parse_record(opcode, data).map_err(|x| mcap_err(path, x))?.into_owned());
            }
        }
    }
    Ok(out)
}

fn parse(bytes: &[u8], path: &str) -> Result<Demonstrations> {
    use mcap::records::Record;
    let mut topics: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut messages: Vec<(u16, Vec<u8>)> = Vec::new();
    let mut stated: Option<u64> = None;
    for record in records(bytes, path)? {
        match record {
            Record::Channel(c) => {
                topics.insert(c.id, (c.topic, c.message_encoding));
            }
            Record::Message { header, data } => messages.push((header.channel_id, data.into_owned())),
            Record::Statistics(st) => stated = Some(st.message_count),
            // A reader may skip records it does not know, but a demonstration set has none: an
            // unknown opcode is a corrupt one (a chunk whose opcode byte flipped would otherwise
            // vanish with its messages, and the file load as another, smaller set).
            Record::Unknown { opcode, .. } => {
                return Err(mcap_err(
                    path,
                    format!("a record of unknown opcode {opcode:#04x} (corrupt file?)"),
                ));
            }
            _ => {}
        }
    }
    // The summary's count, when the file has one, must be the count read.
    if let Some(n) = stated
        && n != messages.len() as u64
    {
        return Err(mcap_err(
            path,
            format!("the summary states {n} messages but the file holds {}", messages.len()),
        ));
    }
    let mut episodes: Vec<(TrajectoryMeta, usize)> = Vec::new();
    let mut steps: Vec<Vec<DemoStep>> = Vec::new();
    for (channel, data) in messages {
        let (topic, encoding) = topics
            .get(&channel)
            .ok_or_else(|| mcap_err(path, format!("a message on unknown channel {channel}")))?;
        if topic != EPISODE_TOPIC && topic != STEP_TOPIC {
            continue;
        }
        if encoding != "json" {
            return Err(mcap_err(path, format!("channel {topic} has encoding {encoding:?}, expected json")));
        }
        if topic == EPISODE_TOPIC {
            let msg: EpisodeMsg = serde_json::from_slice(&data)
                .map_err(|x| mcap_err(path, format!("episode message {}: {x}", episodes.len())))?;
            if msg.episode != episodes.len() {
                return Err(mcap_err(
                    path,
                    format!("episode {} where episode {} was expected", msg.episode, episodes.len()),
                ));
            }
            if episodes.len() >= limits::MAX_TRAJECTORIES {
                return Err(mcap_err(path, format!("more than {} episodes", limits::MAX_TRAJECTORIES)));
            }
            episodes.push((msg.meta, msg.n_steps));
            // Never reserved from the count the file states: the steps grow as they are read.
            steps.push(Vec::new());
        } else {
            let msg: StepMsg =
                serde_json::from_slice(&data).map_err(|x| mcap_err(path, format!("step message: {x}")))?;
            let list = steps.get_mut(msg.episode).ok_or_else(|| {
                mcap_err(path, format!("a step of episode {} before its episode message", msg.episode))
            })?;
            if msg.t != list.len() {
                return Err(mcap_err(
                    path,
                    format!("episode {}: step {} where step {} was expected", msg.episode, msg.t, list.len()),
                ));
            }
            list.push(msg.step);
        }
    }
    let mut trajectories = Vec::with_capacity(episodes.len());
    for (i, ((meta, n_steps), steps)) in episodes.into_iter().zip(steps).enumerate() {
        if steps.len() != n_steps {
            return Err(mcap_err(
                path,
                format!("episode {i} announces {n_steps} steps but holds {}", steps.len()),
            ));
        }
        trajectories.push(Trajectory { meta, steps });
    }
    Ok(Demonstrations { trajectories })
}

/// Writes `demos` to `path` atomically (a temporary file in the same folder, then a rename).
///
/// # Errors
/// [`Error::Io`] naming the path.
pub fn write_mcap(demos: &Demonstrations, path: impl AsRef<Path>) -> Result<()> {
    write_atomic(&to_mcap_bytes(demos)?, path.as_ref())
}

/// Writes `bytes` to `path` atomically: a temporary sibling, synced, then renamed into place.
fn write_atomic(bytes: &[u8], path: &Path) -> Result<()> {
    let io = |p: &Path, x: std::io::Error| Error::Io { path: p.display().to_string(), why: x.to_string() };
    let name = path.file_name().ok_or_else(|| Error::Io {
        path: path.display().to_string(),
        why: "the path names no file".into(),
    })?;
    // A name unique to this call (process, then a per-process counter), created exclusively, so
    // that concurrent saves to one path — from threads or processes — never share a file.
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{}.tmp", std::process::id(), CALLS.fetch_add(1, Ordering::Relaxed)));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(x) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(path, x));
    }
    Ok(())
}

/// Reads a demonstration set written by [`write_mcap`] (or any MCAP file with the same two
/// channels).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::Mcap`] when it is not a valid set.
pub fn read_mcap(path: impl AsRef<Path>) -> Result<Demonstrations> {
    let path = path.as_ref();
    from_mcap_bytes(&read_bytes(path)?, &path.display().to_string())
}

/// The bytes of an MCAP file, refused above [`limits::MAX_BUFFER_BYTES`].
fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let io = |x: std::io::Error| Error::Io { path: path.display().to_string(), why: x.to_string() };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    if len > limits::MAX_BUFFER_BYTES as u64 {
        return Err(mcap_err(
            &path.display().to_string(),
            format!(
                "{len} bytes is over the limit of {} bytes for a demonstration set",
                limits::MAX_BUFFER_BYTES
            ),
        ));
    }
    let mut bytes = limits::try_vec("an MCAP file", len as usize)?;
    std::io::Read::read_to_end(&mut f, &mut bytes).map_err(io)?;
    Ok(bytes)
}

// ---- streamed sessions (issue 12) --------------------------------------------------------------

/// Topic of the raw EEG samples of a streamed session (one message per sample).
pub const EEG_TOPIC: &str = "/eirl/eeg";
/// Topic of the online decoder's decisions of a streamed session.
pub const DECISION_TOPIC: &str = "/eirl/decision";
/// Name of the metadata record of a streamed session (sampling rate, source, decoder settings).
pub const STREAM_METADATA: &str = "eirl.stream";

const EEG_SCHEMA: &str = r#"{"title":"eirl.EegSample","type":"object","properties":{"index":{"type":"integer","minimum":0},"value":{"type":"number"}},"required":["index","value"]}"#;
const DECISION_SCHEMA: &str = r#"{"title":"eirl.Decision","type":"object","properties":{"index":{"type":"integer","minimum":0},"end":{"type":"integer","minimum":0},"window_class":{"type":"integer","minimum":0},"logits":{"type":"array","items":{"type":"number"}},"command":{"type":["integer","null"],"minimum":0},"decode_us":{"type":"number","minimum":0},"latency_us":{"type":"number"}},"required":["index","end","window_class","logits","command","decode_us"]}"#;

/// One decision of the online decoder as saved on [`DECISION_TOPIC`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    /// The decision's number (0, 1, …).
    pub index: u64,
    /// The stream index one past the window's last sample.
    pub end: u64,
    /// The window's decoded class.
    pub window_class: usize,
    /// The window's logits.
    pub logits: Vec<f32>,
    /// The command it completes, if any.
    pub command: Option<usize>,
    /// Decode-and-decide time, µs.
    pub decode_us: f64,
    /// Time from the window's last sample to the decision, µs, when the source timestamps samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_us: Option<f64>,
}

#[derive(Serialize, Deserialize)]
struct EegMsg {
    index: u64,
    value: f32,
}

/// A session driven by a sample stream: the raw EEG (one channel, from stream index 0), the
/// decisions, and the trials whose steps they drove. Each step's `window` is the index of the
/// decision whose command it executed.
///
/// In the file, log times are stream time in nanoseconds from sample 0 (`index / rate`): a
/// sample at its own time, a decision and its step at the time of the decision's `end`, an
/// episode at its first step — so Foxglove shows the trace beside the moves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StreamSession {
    /// The finished trials (the demonstration set `read_mcap` reads back from the same file).
    pub demos: Demonstrations,
    /// The sampling rate, Hz.
    pub rate: f64,
    /// The raw samples.
    pub eeg: Vec<f32>,
    /// The decisions, in order.
    pub decisions: Vec<DecisionRecord>,
    /// Free-form metadata (source, decoder, hop, votes…), saved in the [`STREAM_METADATA`] record.
    pub meta: BTreeMap<String, String>,
}

impl StreamSession {
    /// Checks what the file must hold: a positive finite rate, finite samples and logits,
    /// decisions numbered in order with `end` within the samples, and every step's `window`
    /// naming a decision that carries a command.
    ///
    /// # Errors
    /// [`Error::Mcap`] (naming `path`) describing the first problem.
    pub fn check(&self, path: &str) -> Result<()> {
        let bad = |why: String| Err(mcap_err(path, why));
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return bad(format!("sampling rate {} must be a positive number of Hz", self.rate));
        }
        if let Some(i) = self.eeg.iter().position(|v| !v.is_finite()) {
            return bad(format!("eeg sample {i} is not finite ({})", self.eeg[i]));
        }
        for (i, d) in self.decisions.iter().enumerate() {
            if d.index != i as u64 {
                return bad(format!("decision {i} is numbered {}", d.index));
            }
            if d.end > self.eeg.len() as u64 || (i > 0 && d.end <= self.decisions[i - 1].end) {
                return bad(format!("decision {i} ends at sample {}, out of order or past the eeg", d.end));
            }
            let finite = |v: f64| v.is_finite();
            if !d.logits.iter().all(|v| v.is_finite())
                || !finite(d.decode_us)
                || !d.latency_us.is_none_or(finite)
            {
                return bad(format!("decision {i} has a non-finite logit or time"));
            }
        }
        for (e, traj) in self.demos.trajectories.iter().enumerate() {
            if traj.steps.is_empty() {
                return bad(format!("episode {e} has no step"));
            }
            for (t, step) in traj.steps.iter().enumerate() {
                let d = step.window.and_then(|w| self.decisions.get(usize::try_from(w).ok()?));
                if d.is_none_or(|d| d.command.is_none()) {
                    return bad(format!("episode {e} step {t}: its window names no decision with a command"));
                }
            }
        }
        Ok(())
    }

    fn time(&self, sample: u64) -> u64 {
        (sample as f64 / self.rate * 1e9).round() as u64
    }
}

/// The MCAP bytes of a streamed session: the episode and step channels of [`to_mcap_bytes`] (so
/// [`read_mcap`] reads its trials), plus [`EEG_TOPIC`], [`DECISION_TOPIC`] and the
/// [`STREAM_METADATA`] record, all messages in log-time order.
///
/// # Errors
/// [`Error::Mcap`] when [`StreamSession::check`] fails.
pub fn session_to_mcap_bytes(session: &StreamSession) -> Result<Vec<u8>> {
    session.check("<bytes>")?;
    let e = |why: mcap::McapError| mcap_err("<bytes>", why);
    let mut writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .profile("")
        .library(concat!("eirl-irl ", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))
        .map_err(e)?;
    let none = BTreeMap::new();
    let mut channels = [0u16; 4];
    for (slot, (name, schema, topic)) in [
        ("eirl.Episode", EPISODE_SCHEMA, EPISODE_TOPIC),
        ("eirl.Step", STEP_SCHEMA, STEP_TOPIC),
        ("eirl.Decision", DECISION_SCHEMA, DECISION_TOPIC),
        ("eirl.EegSample", EEG_SCHEMA, EEG_TOPIC),
    ]
    .into_iter()
    .enumerate()
    {
        let id = writer.add_schema(name, "jsonschema", schema.as_bytes()).map_err(e)?;
        channels[slot] = writer.add_channel(id, topic, "json", &none).map_err(e)?;
    }
    let mut meta = session.meta.clone();
    meta.insert("rate".into(), format!("{}", session.rate));
    writer
        .write_metadata(&mcap::records::Metadata { name: STREAM_METADATA.into(), metadata: meta })
        .map_err(e)?;
    // (log time, kind, item): kind 0 episode, 1 step, 2 decision, 3 sample, so that at one time
    // an episode precedes its step; items index the session's lists.
    let mut order: Vec<(u64, u8, usize, usize)> = Vec::new();
    for (ep, traj) in session.demos.trajectories.iter().enumerate() {
        for (t, step) in traj.steps.iter().enumerate() {
            let w = step.window.unwrap_or(0) as usize; // checked above
            let time = session.time(session.decisions[w].end);
            if t == 0 {
                order.push((time, 0, ep, 0));
            }
            order.push((time, 1, ep, t));
        }
    }
    order.extend(session.decisions.iter().enumerate().map(|(i, d)| (session.time(d.end), 2, i, 0)));
    order.extend((0..session.eeg.len()).map(|i| (session.time(i as u64), 3, i, 0)));
    order.sort_unstable();
    let mut seq = [0u32; 4];
    for (time, kind, a, b) in order {
        let k = usize::from(kind);
        let data = match kind {
            0 => {
                let traj = &session.demos.trajectories[a];
                serde_json::to_vec(&EpisodeMsg {
                    episode: a,
                    meta: traj.meta.clone(),
                    n_steps: traj.steps.len(),
                })
            }
            1 => serde_json::to_vec(&StepMsg {
                episode: a,
                t: b,
                step: session.demos.trajectories[a].steps[b],
            }),
            2 => serde_json::to_vec(&session.decisions[a]),
            _ => serde_json::to_vec(&EegMsg { index: a as u64, value: session.eeg[a] }),
        }
        .map_err(|x| mcap_err("<bytes>", x))?;
        let header =
            MessageHeader { channel_id: channels[k], sequence: seq[k], log_time: time, publish_time: time };
        seq[k] = seq[k].wrapping_add(1);
        writer.write_to_known_channel(&header, &data).map_err(e)?;
    }
    writer.finish().map_err(e)?;
    Ok(writer.into_inner().into_inner())
}

/// Writes a streamed session to `path` atomically (temporary sibling, then rename): nothing is
/// written when the session does not pass [`StreamSession::check`].
///
/// # Errors
/// [`Error::Mcap`] for a session that fails the check, [`Error::Io`] naming the path.
pub fn write_session_mcap(session: &StreamSession, path: impl AsRef<Path>) -> Result<()> {
    let path = path.as_ref();
    session.check(&path.display().to_string())?;
    write_atomic(&session_to_mcap_bytes(session)?, path)
}

/// Parses the MCAP bytes of a streamed session; `path` names the source in errors.
///
/// # Errors
/// [`Error::Mcap`] for a file that is not a valid session (the errors of [`from_mcap_bytes`],
/// samples out of order, a missing or bad rate, decisions that fail [`StreamSession::check`]).
pub fn session_from_mcap_bytes(bytes: &[u8], path: &str) -> Result<StreamSession> {
    let demos = from_mcap_bytes(bytes, path)?;
    let parsed = std::panic::catch_unwind(|| records(bytes, path))
        .unwrap_or_else(|_| Err(mcap_err(path, "the mcap reader failed on malformed input")))?;
    use mcap::records::Record;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut session = StreamSession { demos, ..StreamSession::default() };
    let mut rate = None;
    for record in parsed {
        match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
            }
            Record::Metadata(m) if m.name == STREAM_METADATA => {
                rate = m.metadata.get("rate").and_then(|r| r.parse::<f64>().ok());
                session.meta = m.metadata;
                session.meta.remove("rate");
            }
            Record::Message { header, data } => match topics.get(&header.channel_id).map(String::as_str) {
                Some(EEG_TOPIC) => {
                    let m: EegMsg = serde_json::from_slice(&data)
                        .map_err(|x| mcap_err(path, format!("eeg message: {x}")))?;
                    if m.index != session.eeg.len() as u64 {
                        return Err(mcap_err(
                            path,
                            format!("eeg sample {} where {} was expected", m.index, session.eeg.len()),
                        ));
                    }
                    session.eeg.push(m.value);
                }
                Some(DECISION_TOPIC) => session.decisions.push(
                    serde_json::from_slice(&data)
                        .map_err(|x| mcap_err(path, format!("decision message: {x}")))?,
                ),
                _ => {}
            },
            _ => {}
        }
    }
    session.rate =
        rate.ok_or_else(|| mcap_err(path, format!("no {STREAM_METADATA} metadata with a rate")))?;
    session.check(path)?;
    Ok(session)
}

/// Reads a streamed session written by [`write_session_mcap`].
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, else those of [`session_from_mcap_bytes`].
pub fn read_session_mcap(path: impl AsRef<Path>) -> Result<StreamSession> {
    let path = path.as_ref();
    session_from_mcap_bytes(&read_bytes(path)?, &path.display().to_string())
}
