//! Demonstration sets as MCAP files (method.md §8): one channel `/eirl/episode` of episode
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
    let path = path.as_ref();
    let bytes = to_mcap_bytes(demos)?;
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
        f.write_all(&bytes)?;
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
    from_mcap_bytes(&bytes, &path.display().to_string())
}
