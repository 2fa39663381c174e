//! rosbag2's SQLite 3 storage (`.db3`, the default before Iron), read through the same
//! block interface as MCAP files: opening indexes the `messages` table in log-time order (no
//! data read) and cuts it into blocks of [`BLOCK_MESSAGES`]; a block is loaded by one range
//! query. Tables as rosbag2 and Python `rosbags` write them (schema versions 1 to 9): `topics`
//! (`id`, `name`, `type`, `serialization_format`, and from later versions
//! `offered_qos_profiles`, `type_description_hash`), `messages` (`id`, `topic_id`,
//! `timestamp`, `data`), optionally `message_definitions` (`topic_type`, `encoding`,
//! `encoded_message_definition`). SQLite keeps only the receive time: publish time = log time.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;
use std::sync::Arc;

use rusqlite::{Connection as Db, OpenFlags};

use crate::mcap_file::{Block, BlockKind, Connection, FileIndex, LoadedBlock};
use crate::parse::MessageHeader;

/// Messages per block: memory per loaded block stays small, queries stay few.
const BLOCK_MESSAGES: usize = 1000;

/// An open `.db3` file and what its index found.
pub(crate) struct Db3 {
    db: Db,
}

impl std::fmt::Debug for Db3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Db3").finish_non_exhaustive()
    }
}

/// Log times are INTEGER nanoseconds; a negative one (never written by rosbag2) reads as 0.
fn ns(t: i64) -> u64 {
    u64::try_from(t).unwrap_or(0)
}

/// A topic id as a channel id; ids that do not fit are out of the reader's range.
fn channel_id(id: i64) -> u16 {
    u16::try_from(id).unwrap_or(u16::MAX)
}

fn columns(db: &Db, table: &str) -> rusqlite::Result<HashSet<String>> {
    let mut st = db.prepare(&format!("PRAGMA table_info({table})"))?;
    let names = st.query_map([], |r| r.get::<_, String>(1))?;
    names.collect()
}

impl Db3 {
    /// Opens and indexes a `.db3` file, read-only. The error says why it is not a usable
    /// rosbag2 SQLite file (damaged database, missing table or column).
    pub(crate) fn open(path: &Path) -> Result<(Self, FileIndex), String> {
        let db = Db::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| format!("SQLite: {e}"))?;
        let index = Self::index(&db).map_err(|e| match e {
            IndexError::Sql(e) => format!("SQLite: {e}"),
            IndexError::Layout(s) => s,
        })?;
        Ok((Self { db }, index))
    }

    fn index(db: &Db) -> Result<FileIndex, IndexError> {
        let topic_cols = columns(db, "topics")?;
        let message_cols = columns(db, "messages")?;
        for (table, cols, needed) in [
            (
                "topics",
                &topic_cols,
                &["id", "name", "type", "serialization_format"][..],
            ),
            (
                "messages",
                &message_cols,
                &["id", "topic_id", "timestamp", "data"][..],
            ),
        ] {
            if cols.is_empty() {
                return Err(IndexError::Layout(format!(
                    "not a rosbag2 SQLite bag: no `{table}` table"
                )));
            }
            if let Some(c) = needed.iter().find(|c| !cols.contains(**c)) {
                return Err(IndexError::Layout(format!(
                    "not a rosbag2 SQLite bag: table `{table}` has no column `{c}`"
                )));
            }
        }
        let definitions = Self::definitions(db)?;
        let optional = |c: &str| {
            if topic_cols.contains(c) {
                c.to_owned()
            } else {
                "''".to_owned()
            }
        };
        let sql = format!(
            "SELECT id, name, type, serialization_format, {}, {} FROM topics ORDER BY id",
            optional("offered_qos_profiles"),
            optional("type_description_hash")
        );
        let mut channels = HashMap::new();
        let mut st = db.prepare(&sql)?;
        let mut rows = st.query([])?;
        while let Some(r) = rows.next()? {
            let id: i64 = r.get(0)?;
            let cid = u16::try_from(id)
                .ok()
                .filter(|c| *c != u16::MAX)
                .ok_or_else(|| {
                    IndexError::Layout(format!("topic id {id} is out of range (0 to 65534)"))
                })?;
            let type_name: String = r.get(2)?;
            let (schema_encoding, definition) =
                definitions.get(&type_name).cloned().unwrap_or_default();
            channels.insert(
                cid,
                Arc::new(Connection {
                    topic: r.get(1)?,
                    type_name,
                    message_encoding: r.get(3)?,
                    schema_encoding,
                    definition,
                    offered_qos_profiles: r.get::<_, Option<String>>(4)?.unwrap_or_default(),
                    type_description_hash: r.get::<_, Option<String>>(5)?.unwrap_or_default(),
                }),
            );
        }
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        let mut blocks = Vec::new();
        let mut st =
            db.prepare("SELECT timestamp, id, topic_id FROM messages ORDER BY timestamp, id")?;
        let mut rows = st.query([])?;
        let mut block: Option<(i64, i64, i64, i64, usize, HashSet<u16>)> = None;
        let flush = |b: (i64, i64, i64, i64, usize, HashSet<u16>), blocks: &mut Vec<Block>| {
            let (t0, id0, t1, id1, _, chans) = b;
            let mut channels: Vec<u16> = chans.into_iter().collect();
            channels.sort_unstable();
            blocks.push(Block {
                kind: BlockKind::Db3 {
                    from: (t0, id0),
                    to: (t1, id1),
                },
                start: ns(t0),
                end: ns(t1),
                channels,
            });
        };
        while let Some(r) = rows.next()? {
            let (t, id, topic): (i64, i64, i64) = (r.get(0)?, r.get(1)?, r.get(2)?);
            let c = channel_id(topic);
            *counts.entry(c).or_default() += 1;
            let b = block.get_or_insert_with(|| (t, id, t, id, 0, HashSet::new()));
            b.2 = t;
            b.3 = id;
            b.4 += 1;
            b.5.insert(c);
            if b.4 >= BLOCK_MESSAGES {
                flush(block.take().expect("just set"), &mut blocks);
            }
        }
        if let Some(b) = block.take() {
            flush(b, &mut blocks);
        }
        let start = blocks.first().map(|b| b.start);
        let end = blocks.last().map(|b| b.end);
        Ok(FileIndex {
            channels,
            counts,
            blocks,
            start,
            end,
        })
    }

    /// `type -> (encoding, definition)` from `message_definitions`, where the table exists.
    fn definitions(db: &Db) -> Result<HashMap<String, (String, String)>, IndexError> {
        let cols = columns(db, "message_definitions")?;
        let mut out = HashMap::new();
        if !["topic_type", "encoding", "encoded_message_definition"]
            .iter()
            .all(|c| cols.contains(*c))
        {
            return Ok(out);
        }
        let mut st = db.prepare(
            "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
        )?;
        let mut rows = st.query([])?;
        while let Some(r) = rows.next()? {
            let ty: String = r.get(0)?;
            let enc: Option<String> = r.get(1)?;
            let def: Option<String> = r.get(2)?;
            out.insert(ty, (enc.unwrap_or_default(), def.unwrap_or_default()));
        }
        Ok(out)
    }

    /// The messages of one block, in log-time order.
    pub(crate) fn load(&self, from: (i64, i64), to: (i64, i64)) -> Result<LoadedBlock, String> {
        let run = || -> rusqlite::Result<LoadedBlock> {
            let mut st = self.db.prepare_cached(
                "SELECT id, topic_id, timestamp, data FROM messages \
                 WHERE (timestamp, id) >= (?1, ?2) AND (timestamp, id) <= (?3, ?4) \
                 ORDER BY timestamp, id",
            )?;
            let mut rows = st.query([from.0, from.1, to.0, to.1])?;
            let mut data = Vec::new();
            let mut messages = Vec::new();
            while let Some(r) = rows.next()? {
                let id: i64 = r.get(0)?;
                let t = ns(r.get(2)?);
                let blob = match r.get_ref(3)? {
                    rusqlite::types::ValueRef::Blob(b) => b,
                    rusqlite::types::ValueRef::Null => &[],
                    other => {
                        return Err(rusqlite::Error::InvalidColumnType(
                            3,
                            "data".into(),
                            other.data_type(),
                        ));
                    }
                };
                let range = data.len()..data.len() + blob.len();
                data.extend_from_slice(blob);
                messages.push((
                    MessageHeader {
                        channel_id: channel_id(r.get(1)?),
                        sequence: u32::try_from(id).unwrap_or(0),
                        log_time: t,
                        publish_time: t,
                    },
                    range,
                ));
            }
            Ok(LoadedBlock {
                data: Arc::new(data),
                messages,
            })
        };
        run().map_err(|e| format!("SQLite: {e}"))
    }
}

enum IndexError {
    Sql(rusqlite::Error),
    Layout(String),
}

impl From<rusqlite::Error> for IndexError {
    fn from(e: rusqlite::Error) -> Self {
        Self::Sql(e)
    }
}
