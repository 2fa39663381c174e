//! Rewriting a damaged bag (typically the last file of a recording cut by power loss) into a
//! clean one that every tool reads: what `mcap recover` does for one file, for a whole bag.

use std::path::Path;

use crate::error::BagError;
use crate::metadata::BagMetadata;
use crate::reader::{BagReader, Filter};
use crate::report::ReadReport;
use crate::writer::{BagWriter, TopicSpec, WriterOptions};

/// Reads every message that can be read from `src` (a bag directory or `.mcap`) and writes
/// them, in log-time order and byte for byte, to the new bag `dst`. Returns the new bag's
/// metadata and what could not be read from `src`.
pub fn recover(
    src: &Path,
    dst: &Path,
    options: WriterOptions,
) -> Result<(BagMetadata, ReadReport), BagError> {
    let mut reader = BagReader::open(src)?;
    let mut report = reader.report().clone();
    let mut writer = BagWriter::create(dst, options)?;
    let mut ids = std::collections::HashMap::new();
    let mut messages = reader.messages(&Filter::all());
    for m in messages.by_ref() {
        let c = &m.connection;
        let key = (c.topic.clone(), c.type_name.clone());
        let id = match ids.get(&key) {
            Some(&id) => id,
            None => {
                let id = writer.add_topic(TopicSpec {
                    name: c.topic.clone(),
                    type_name: c.type_name.clone(),
                    definition: c.definition.clone(),
                    qos: c.qos(),
                    type_description_hash: c.type_description_hash.clone(),
                })?;
                ids.insert(key, id);
                id
            }
        };
        writer.write_raw(id, m.log_time, m.publish_time, m.data())?;
    }
    report
        .issues
        .extend(messages.report().issues.iter().cloned());
    Ok((writer.close()?, report))
}
