//! Damaged bags: read what can be read, report what could not, never panic.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use proptest::prelude::*;
use swan_bag::{
    BagError, BagReader, BagWriter, Filter, IssueKind, QosProfile, ReadOptions, WriterOptions,
};

/// Small chunks, so that a bag has many and damage to one leaves the others.
fn small_chunks() -> WriterOptions {
    WriterOptions {
        chunk_size_bytes: 1500,
        sync_chunks: false,
        ..Default::default()
    }
}

fn only_mcap(dir: &Path) -> PathBuf {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("ls")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert_eq!(files.len(), 1);
    files.remove(0)
}

/// `(offset, total length)` of each top-level chunk record, walking the records.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        if op == 0x06 {
            out.push((pos, 9 + len));
        }
        if op == 0x0F {
            break;
        }
        pos += 9 + len;
    }
    out
}

/// Topic, log time and payload of a message read back.
type Read = (String, i64, Vec<u8>);

fn read_all(path: &Path) -> (Vec<Read>, Vec<IssueKind>) {
    let mut r = BagReader::open(path).expect("open");
    let mut issues: Vec<IssueKind> = r.report().issues.iter().map(|i| i.kind.clone()).collect();
    let mut it = r.messages(&Filter::all());
    let msgs: Vec<_> = it
        .by_ref()
        .map(|m| (m.topic().to_owned(), m.log_time.nanos, m.data().to_vec()))
        .collect();
    issues.extend(it.report().issues.iter().map(|i| i.kind.clone()));
    (msgs, issues)
}

#[test]
fn truncated_file_reads_every_complete_chunk() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(&dir, small_chunks(), 60, 40);
    let file = only_mcap(&dir);
    let (intact, issues) = read_all(&dir);
    assert!(issues.is_empty(), "{issues:?}");
    assert_eq!(intact.len(), 100);

    let bytes = std::fs::read(&file).expect("read");
    let cs = chunks(&bytes);
    assert!(cs.len() >= 5, "only {} chunks", cs.len());
    // Cut in the middle of the fourth chunk: as if power was lost while writing it.
    let (at, len) = cs[3];
    std::fs::write(&file, &bytes[..at + len / 2]).expect("truncate");
    let (got, issues) = read_all(&dir);
    assert!(issues.contains(&IssueKind::NoSummary), "{issues:?}");
    assert!(
        issues
            .iter()
            .any(|i| matches!(i, IssueKind::TruncatedRecord { opcode: 0x06, .. })),
        "{issues:?}"
    );
    // Exactly the messages of the first three chunks, unchanged, in order.
    assert!(!got.is_empty() && got.len() < intact.len());
    assert_eq!(got, intact[..got.len()]);
    let info = BagReader::open(&dir).expect("open").info();
    assert_eq!(info.message_count as usize, got.len());
}

#[test]
fn power_loss_keeps_everything_flushed() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    for i in 0..25 {
        w.write(
            "/scan",
            &[QosProfile::sensor_data()],
            scan_time(i),
            &scan(i, 1080),
        )
        .expect("write");
    }
    w.flush().expect("flush");
    for i in 25..30 {
        w.write(
            "/scan",
            &[QosProfile::sensor_data()],
            scan_time(i),
            &scan(i, 1080),
        )
        .expect("write");
    }
    // No close, no drop: the process dies with the last chunk still in memory.
    std::mem::forget(w);
    // metadata.yaml already lists the file being written.
    let meta = swan_bag::BagMetadata::read(&dir).expect("metadata.yaml written at start");
    assert_eq!(meta.relative_file_paths, vec!["bag_0.mcap"]);
    assert_eq!(
        meta.topics_with_message_count[0].topic_metadata.name,
        "/scan"
    );
    let mut r = BagReader::open(&dir).expect("open");
    assert!(
        r.report()
            .issues
            .iter()
            .any(|i| i.kind == IssueKind::NoSummary)
    );
    let n = r
        .messages(&Filter::all())
        .map(|m| {
            m.decode::<swan_msgs::sensor_msgs::LaserScan>()
                .expect("decode")
        })
        .enumerate()
        .inspect(|(i, s)| assert_eq!(*s, scan(*i, 1080)))
        .count();
    assert_eq!(n, 25);
}

#[test]
fn corrupt_chunk_is_skipped_with_its_crc() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (name, compression) in [
        ("zstd", swan_bag::ChunkCompression::Zstd { level: 0 }),
        ("plain", swan_bag::ChunkCompression::None),
    ] {
        let dir = tmp.path().join(name);
        write_standard_bag(
            &dir,
            WriterOptions {
                compression,
                ..small_chunks()
            },
            60,
            40,
        );
        let file = only_mcap(&dir);
        let (intact, _) = read_all(&dir);
        let mut bytes = std::fs::read(&file).expect("read");
        let (at, len) = chunks(&bytes)[2];
        // Flip bytes near the end of the chunk's data (past its header).
        for b in &mut bytes[at + len - 40..at + len - 30] {
            *b ^= 0x5A;
        }
        std::fs::write(&file, &bytes).expect("write");
        let (got, issues) = read_all(&dir);
        assert!(
            issues.iter().any(|i| matches!(
                i,
                IssueKind::BadChunkCrc { .. } | IssueKind::Decompress { .. }
            )),
            "{name}: {issues:?}"
        );
        assert!(
            got.len() < intact.len() && got.len() >= intact.len() - 20,
            "{name}"
        );
        assert!(
            got.iter().all(|m| intact.contains(m)),
            "{name}: altered message"
        );
        // The summary's statistics tell how many were lost, per topic.
        let lost: u64 = issues
            .iter()
            .map(|i| match i {
                IssueKind::MessagesLost { listed, read, .. } => listed - read,
                _ => 0,
            })
            .sum();
        assert_eq!(
            lost as usize,
            intact.len() - got.len(),
            "{name}: {issues:?}"
        );
    }
}

#[test]
fn garbage_over_a_chunk_header_resyncs_at_the_next_chunk() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(&dir, small_chunks(), 60, 40);
    let file = only_mcap(&dir);
    let (intact, _) = read_all(&dir);
    let mut bytes = std::fs::read(&file).expect("read");
    let cs = chunks(&bytes);
    let (at, _) = cs[1];
    for (k, b) in bytes[at..at + 30].iter_mut().enumerate() {
        *b = (k as u8).wrapping_mul(37).wrapping_add(0x91);
    }
    // Also drop the summary, so the damaged region is met by the scan, not skipped by index.
    let (last, last_len) = *cs.last().expect("chunks");
    bytes.truncate(last + last_len);
    std::fs::write(&file, &bytes).expect("write");
    let (got, issues) = read_all(&dir);
    assert!(issues.contains(&IssueKind::Garbage), "{issues:?}");
    assert!(got.len() < intact.len() && got.len() >= intact.len() - 20);
    assert!(got.iter().all(|m| intact.contains(m)));
    // Messages after the damage were recovered.
    assert_eq!(got.last(), intact.last());
}

#[test]
fn bag_without_metadata_yaml_is_read_from_its_files() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(
        &dir,
        WriterOptions {
            split_size_bytes: Some(4096),
            compression: swan_bag::ChunkCompression::None,
            ..small_chunks()
        },
        60,
        40,
    );
    let (intact, _) = read_all(&dir);
    std::fs::remove_file(dir.join("metadata.yaml")).expect("rm");
    let mut r = BagReader::open(&dir).expect("open");
    assert!(r.files().len() > 2, "expected a split bag");
    assert_eq!(r.report().issues[0].kind, IssueKind::MissingMetadata);
    let got: Vec<_> = r
        .messages(&Filter::all())
        .map(|m| (m.topic().to_owned(), m.log_time.nanos, m.data().to_vec()))
        .collect();
    assert_eq!(got, intact);
}

#[test]
fn missing_split_file_is_reported_and_the_rest_read() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(
        &dir,
        WriterOptions {
            split_size_bytes: Some(4096),
            compression: swan_bag::ChunkCompression::None,
            ..small_chunks()
        },
        60,
        40,
    );
    std::fs::remove_file(dir.join("bag_1.mcap")).expect("rm");
    let (got, issues) = read_all(&dir);
    assert!(issues.contains(&IssueKind::MissingFile), "{issues:?}");
    assert!(!got.is_empty() && got.len() < 100);
}

#[test]
fn unknown_channel_messages_are_counted_not_yielded() {
    // An unchunked MCAP whose channel record was lost: messages reference channel 7.
    let tmp = tempfile::tempdir().expect("tmp");
    let path = tmp.path().join("lost_channel.mcap");
    let mut b = b"\x89MCAP0\r\n".to_vec();
    for i in 0..3u64 {
        let mut body = 7u16.to_le_bytes().to_vec();
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&(i * 10).to_le_bytes());
        body.extend_from_slice(&(i * 10).to_le_bytes());
        body.extend_from_slice(&[0, 1, 0, 0]);
        b.push(0x05);
        b.extend_from_slice(&(body.len() as u64).to_le_bytes());
        b.extend_from_slice(&body);
    }
    std::fs::write(&path, &b).expect("write");
    let mut r = BagReader::open(&path).expect("open");
    let mut it = r.messages(&Filter::all());
    assert_eq!(it.by_ref().count(), 0);
    assert!(
        it.report().issues.iter().any(|i| i.kind
            == IssueKind::UnknownChannel {
                channel_id: 7,
                messages: 3
            }),
        "{:?}",
        it.report()
    );
}

#[test]
fn not_a_bag_is_an_error_not_a_panic() {
    let tmp = tempfile::tempdir().expect("tmp");
    let empty = tmp.path().join("empty.mcap");
    std::fs::write(&empty, b"").expect("write");
    assert!(matches!(
        BagReader::open(&empty),
        Err(BagError::NotABag { .. })
    ));
    let text = tmp.path().join("notes.mcap");
    std::fs::write(&text, b"hello, this is not a bag at all").expect("write");
    assert!(matches!(
        BagReader::open(&text),
        Err(BagError::NotABag { .. })
    ));
    let dir = tmp.path().join("nothing");
    std::fs::create_dir(&dir).expect("mkdir");
    assert!(matches!(
        BagReader::open(&dir),
        Err(BagError::NotABag { .. })
    ));
    assert!(matches!(
        BagReader::open(tmp.path().join("absent")),
        Err(BagError::Io { .. })
    ));
}

fn sample_bag() -> Vec<u8> {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(
        &dir,
        WriterOptions {
            chunk_size_bytes: 600,
            sync_chunks: false,
            ..Default::default()
        },
        12,
        8,
    );
    std::fs::read(only_mcap(&dir)).expect("read")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]
    /// Property: whatever bytes are overwritten or cut off, opening and reading never panics,
    /// and every message read back is one that was written.
    #[test]
    fn damaged_bytes_never_panic(
        cut in proptest::option::of(0usize..100_000),
        edits in proptest::collection::vec((0usize..100_000, any::<u8>()), 0..12),
    ) {
        let good = sample_bag();
        let tmp = tempfile::tempdir().expect("tmp");
        let good_path = tmp.path().join("good.mcap");
        std::fs::write(&good_path, &good).expect("write");
        let (intact, _) = read_all(&good_path);
        let mut bytes = good.clone();
        for (at, v) in edits {
            let n = bytes.len();
            bytes[at % n] = v;
        }
        if let Some(c) = cut {
            bytes.truncate(c % (good.len() + 1));
        }
        let path = tmp.path().join("bad.mcap");
        std::fs::write(&path, &bytes).expect("write");
        let opts = ReadOptions { max_record_bytes: 1 << 20, ..Default::default() };
        if let Ok(mut r) = BagReader::open_with(&path, opts) {
            let _ = r.info().to_string();
            for m in r.messages(&Filter::all()) {
                // Chunk CRCs cover log times and payloads (topic names live in channel
                // records, which an edit may alter), so a message that survives is intact.
                let key = (m.log_time.nanos, m.data().to_vec());
                prop_assert!(intact.iter().any(|(_, t, d)| (*t, d) == (key.0, &key.1)));
                let _ = m.decode::<swan_msgs::sensor_msgs::LaserScan>();
            }
        }
    }
}

/// Regression (found by the fuzz target): a chunk header whose compressed size makes
/// `header + compressed size` overflow `u64` must be rejected, not wrap or panic.
#[test]
fn regression_chunk_size_overflow() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz_chunk_size_overflow.mcap");
    let mut r = BagReader::open(&path).expect("open");
    assert!(!r.report().is_clean());
    let mut it = r.messages(&Filter::all());
    for m in it.by_ref() {
        let _ = m.decode::<swan_msgs::sensor_msgs::LaserScan>();
    }
    let _ = it.report().to_string();
}

/// The crash-safety bound: a chunk never spans more than `chunk_max_duration_ns` of log time,
/// so a power loss at a low data rate costs at most that much.
#[test]
fn chunks_close_after_their_maximum_duration() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            chunk_max_duration_ns: 500_000_000,
            sync_chunks: false,
            ..Default::default()
        },
    )
    .expect("create");
    // 10 Hz small messages for 3 s: far below the 1 MiB chunk size.
    for i in 0..30 {
        w.write(
            "/cmd_vel",
            &[QosProfile::reliable()],
            scan_time(i),
            &twist(i),
        )
        .expect("write");
    }
    w.close().expect("close");
    let bytes = std::fs::read(only_mcap(&dir)).expect("read");
    let cs = chunks(&bytes);
    // Each chunk takes the messages of 0.5 s and closes with the one that reaches it: 0.6 s.
    assert_eq!(cs.len(), 5, "chunks for 3 s of messages");
    for (at, _) in cs {
        let start = u64::from_le_bytes(bytes[at + 9..at + 17].try_into().expect("8"));
        let end = u64::from_le_bytes(bytes[at + 17..at + 25].try_into().expect("8"));
        assert!(end - start <= 500_000_000, "chunk spans {} ns", end - start);
    }
}
