//! MCAP time series, zstd-compressed chunks, with JSON-schema or protobuf channels (Foxglove and
//! Rerun show them as they are) and the artifact metadata in a `wespr` metadata record.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use serde_json::Value;

use super::{ArtifactMeta, MCAP_METADATA_NAME};

pub struct McapArtifactWriter {
    writer: mcap::Writer<BufWriter<File>>,
    sequences: BTreeMap<u16, u32>,
}

/// A channel handle returned by [`McapArtifactWriter::json_channel`].
#[derive(Debug, Clone, Copy)]
pub struct Channel(u16);

impl McapArtifactWriter {
    pub fn create(path: &Path, meta: &ArtifactMeta) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Per-message index records are 16 uncompressed bytes for every message, a third of
            // a flight file; readers seek by the chunk indexes, which stay.
            .emit_message_indexes(false)
            .profile("")
            .library(format!("wespr {}", env!("CARGO_PKG_VERSION")));
        let mut writer = options.create(BufWriter::new(file))?;
        writer.write_metadata(&Metadata { name: MCAP_METADATA_NAME.into(), metadata: meta.to_map() })?;
        Ok(McapArtifactWriter { writer, sequences: BTreeMap::new() })
    }

    /// A channel of JSON messages described by a JSON Schema.
    pub fn json_channel(&mut self, topic: &str, schema_name: &str, json_schema: &Value) -> Result<Channel> {
        let schema = self.writer.add_schema(schema_name, "jsonschema", json_schema.to_string().as_bytes())?;
        Ok(Channel(self.writer.add_channel(schema, topic, "json", &BTreeMap::new())?))
    }

    /// A channel of protobuf messages: `schema_name` (e.g. `foxglove.PoseInFrame`) and the
    /// serialized `FileDescriptorSet` that defines it; `metadata` for the channel record.
    pub fn protobuf_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        descriptor_set: &[u8],
        metadata: &BTreeMap<String, String>,
    ) -> Result<Channel> {
        let schema = self.writer.add_schema(schema_name, "protobuf", descriptor_set)?;
        Ok(Channel(self.writer.add_channel(schema, topic, "protobuf", metadata)?))
    }

    pub fn write_json(&mut self, channel: Channel, log_time_ns: u64, message: &Value) -> Result<()> {
        self.write(channel, log_time_ns, message.to_string().as_bytes())
    }

    /// One message of `channel`, already encoded.
    pub fn write(&mut self, channel: Channel, log_time_ns: u64, data: &[u8]) -> Result<()> {
        let sequence = self.sequences.entry(channel.0).or_default();
        *sequence += 1;
        let header = MessageHeader { channel_id: channel.0, sequence: *sequence, log_time: log_time_ns, publish_time: log_time_ns };
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.writer.finish()?;
        let file = self.writer.into_inner().into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        Ok(())
    }
}

/// Per-channel message counts and the time span, for `wespr inspect`.
#[derive(Debug)]
pub struct McapSummary {
    /// (topic, schema name, message count)
    pub channels: Vec<(String, String, u64)>,
    pub start_ns: u64,
    pub end_ns: u64,
}

fn load(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

fn summary_of(bytes: &[u8], path: &Path) -> Result<mcap::Summary> {
    mcap::Summary::read(bytes)
        .with_context(|| format!("{}: not a valid MCAP file", path.display()))?
        .with_context(|| format!("{}: MCAP file has no summary section (was it finished?)", path.display()))
}

pub fn read_meta(path: &Path) -> Result<ArtifactMeta> {
    let bytes = load(path)?;
    let summary = summary_of(&bytes, path)?;
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == MCAP_METADATA_NAME)
        .with_context(|| format!("{}: not a wespr artifact (no {MCAP_METADATA_NAME:?} metadata record)", path.display()))?;
    let record = mcap::read::metadata(&bytes, index).with_context(|| format!("{}: unreadable metadata record", path.display()))?;
    ArtifactMeta::from_map(&record.metadata, path)
}

pub fn summary(path: &Path) -> Result<McapSummary> {
    let bytes = load(path)?;
    let summary = summary_of(&bytes, path)?;
    let stats = summary.stats.as_ref();
    let channels = summary
        .channels
        .values()
        .map(|c| {
            let count = stats.and_then(|s| s.channel_message_counts.get(&c.id).copied()).unwrap_or(0);
            (c.topic.clone(), c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(), count)
        })
        .collect();
    Ok(McapSummary { channels, start_ns: stats.map_or(0, |s| s.message_start_time), end_ns: stats.map_or(0, |s| s.message_end_time) })
}

/// One message as read: its channel's topic and metadata, its log time and its bytes.
pub struct RawMessage {
    pub topic: String,
    pub metadata: BTreeMap<String, String>,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Every message, in file order.
pub fn read_messages(path: &Path) -> Result<Vec<RawMessage>> {
    let bytes = load(path)?;
    mcap::MessageStream::new(&bytes)?
        .map(|m| {
            let m = m.with_context(|| format!("{}: corrupt MCAP record", path.display()))?;
            Ok(RawMessage { topic: m.channel.topic.clone(), metadata: m.channel.metadata.clone(), log_time: m.log_time, data: m.data.into_owned() })
        })
        .collect()
}

/// Every message as (topic, log time, JSON value), in file order.
pub fn read_json_messages(path: &Path) -> Result<Vec<(String, u64, Value)>> {
    read_messages(path)?
        .into_iter()
        .map(|m| {
            let value = serde_json::from_slice(&m.data).with_context(|| format!("{}: message on {} is not JSON", path.display(), m.topic))?;
            Ok((m.topic, m.log_time, value))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artifact::Lineage;
    use semver::Version;
    use serde_json::json;

    #[test]
    fn json_channels_and_metadata_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let meta = ArtifactMeta {
            schema: "wespr.test".into(),
            schema_version: Version::new(1, 0, 0),
            lineage: Lineage::standalone("test"),
            attrs: json!({}),
        };
        let mut w = McapArtifactWriter::create(&path, &meta).unwrap();
        let ch = w.json_channel("/pose", "Pose", &json!({"type": "object"})).unwrap();
        for k in 0..5u64 {
            w.write_json(ch, k * 10_000_000, &json!({"x": k})).unwrap();
        }
        w.finish().unwrap();

        assert_eq!(read_meta(&path).unwrap(), meta);
        let s = summary(&path).unwrap();
        assert_eq!(s.channels, vec![("/pose".to_string(), "Pose".to_string(), 5)]);
        assert_eq!((s.start_ns, s.end_ns), (0, 40_000_000));
        let messages = read_json_messages(&path).unwrap();
        assert_eq!(messages[3], ("/pose".to_string(), 30_000_000, json!({"x": 3})));
    }
}
