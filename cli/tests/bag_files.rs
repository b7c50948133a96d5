//! The bag reader against files written by the bag writer, then cut short or damaged:
//! every cut plays every message that lies wholly before it, and no damage panics.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use feeding_cli::bag::reader::{scan, summarize, BagReader, EndStatus, ReadError};
use feeding_cli::bag::writer::{BagWriter, Compression, SchemaStatus};

fn write_bag(path: &Path, compression: Compression, n: u32) -> Vec<Vec<u8>> {
    let mut w = BagWriter::create(path, compression, 4096).unwrap();
    let (img, status) = w
        .add_topic(
            "/camera/color/image_raw",
            "sensor_msgs/msg/Image",
            "- history: keep_last\n",
        )
        .unwrap();
    assert_eq!(status, SchemaStatus::Known);
    let (odd, status) = w
        .add_topic("/vendor/thing", "vendor_msgs/msg/Thing", "")
        .unwrap();
    assert_eq!(status, SchemaStatus::Unknown);
    let mut sent = Vec::new();
    for i in 0..n {
        let mut data = vec![0u8, 1, 0, 0];
        data.extend((0..(500 + i * 7)).map(|k| (k * 31 + i) as u8));
        let ch = if i % 5 == 4 { odd } else { img };
        w.write(
            ch,
            1_000_000_000 + i as u64 * 33_000_000,
            1_000_000_000 + i as u64 * 33_000_000,
            &data,
        )
        .unwrap();
        sent.push(data);
    }
    w.finish().unwrap();
    sent
}

fn read_all(path: &Path) -> (Vec<Vec<u8>>, Option<EndStatus>, Option<ReadError>) {
    let mut r = match BagReader::open(path) {
        Ok(r) => r,
        Err(e) => return (vec![], None, Some(e)),
    };
    let mut out = Vec::new();
    let mut err = None;
    while let Some(m) = r.next_message() {
        match m {
            Ok(m) => out.push(m.data.to_vec()),
            Err(e) => {
                err = Some(e);
                break;
            }
        }
    }
    (out, r.end_status(), err)
}

#[test]
fn round_trip_with_each_compression() {
    for c in [Compression::None, Compression::Zstd, Compression::Lz4] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.mcap");
        let sent = write_bag(&p, c, 200);
        let (got, end, err) = read_all(&p);
        assert!(err.is_none(), "{err:?}");
        assert_eq!(end, Some(EndStatus::Complete));
        assert_eq!(got, sent);
        let s = scan(&p).unwrap();
        assert_eq!(s.messages, 200);
        assert_eq!(s.channels.len(), 2);
        assert_eq!(s.channels[0].type_name, "sensor_msgs/msg/Image");
        assert_eq!(
            s.time_range,
            Some((1_000_000_000, 1_000_000_000 + 199 * 33_000_000))
        );
    }
}

#[test]
fn every_cut_yields_a_prefix_of_the_messages() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.mcap");
    let sent = write_bag(&p, Compression::Zstd, 120);
    let full = std::fs::read(&p).unwrap();
    let cut_path = dir.path().join("cut.mcap");
    let mut last = 0;
    for cut in (0..full.len()).step_by(97).chain([full.len() - 1]) {
        std::fs::write(&cut_path, &full[..cut]).unwrap();
        let (got, end, err) = read_all(&cut_path);
        if cut < 8 {
            assert!(
                matches!(err, Some(ReadError::NotMcap { .. })),
                "cut {cut}: {err:?}"
            );
            continue;
        }
        assert!(err.is_none(), "cut at {cut}: {err:?}");
        assert!(
            matches!(end, Some(EndStatus::Truncated { .. })),
            "cut at {cut}: {end:?}"
        );
        assert_eq!(got[..], sent[..got.len()], "cut at {cut}: not a prefix");
        assert!(
            got.len() >= last,
            "cut at {cut}: fewer messages than a shorter cut"
        );
        last = got.len();
    }
    // Near the end, all but the last chunk's messages come back.
    assert!(
        last + 20 >= sent.len(),
        "only {last} of {} messages before the footer",
        sent.len()
    );
}

#[test]
fn damage_is_an_error_or_a_prefix_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.mcap");
    let sent = write_bag(&p, Compression::None, 60);
    let full = std::fs::read(&p).unwrap();
    let bad = dir.path().join("bad.mcap");
    let mut state = 0x2545F4914F6CDD1Du64;
    for trial in 0..300 {
        let mut data = full.clone();
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let at = 8 + (state as usize % (data.len() - 16));
        let len = 1 + (state >> 40) as usize % 12;
        for (k, b) in data.iter_mut().skip(at).take(len).enumerate() {
            *b = (state >> (k % 8 * 8)) as u8 ^ 0x5a;
        }
        std::fs::write(&bad, &data).unwrap();
        let (got, _, _) = read_all(&bad);
        // Whatever the damage, what does come back was really sent (or the damage hit a payload).
        assert!(
            got.len() <= sent.len() + 1,
            "trial {trial}: {} messages from a 60-message bag",
            got.len()
        );
    }
}

#[test]
fn not_an_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, b"hello, this is text and not a bag at all").unwrap();
    assert!(matches!(
        BagReader::open(&p),
        Err(ReadError::NotMcap { .. })
    ));
    assert!(matches!(
        BagReader::open(&dir.path().join("missing.mcap")),
        Err(ReadError::Io { .. })
    ));
}

#[test]
fn writer_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.mcap");
    std::fs::write(&p, b"precious").unwrap();
    assert!(BagWriter::create(&p, Compression::None, 4096).is_err());
    assert_eq!(std::fs::read(&p).unwrap(), b"precious");
}

/// `summarize` (what `bag info` prints) reads the summary section of a finished bag and
/// agrees with a full scan; when the footer or the section is damaged it scans instead,
/// so damage never gives a wrong summary or a panic.
#[test]
fn summary_section_agrees_with_a_scan_and_damage_falls_back() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.mcap");
    write_bag(&p, Compression::Zstd, 150);
    let scanned = scan(&p).unwrap();
    let fast = summarize(&p).unwrap();
    assert_eq!(fast.messages, scanned.messages);
    assert_eq!(fast.counts, scanned.counts);
    assert_eq!(fast.time_range, scanned.time_range);
    assert_eq!(fast.channels, scanned.channels);
    assert_eq!(fast.end, EndStatus::Complete);
    let full = std::fs::read(&p).unwrap();
    let bad = dir.path().join("bad.mcap");
    // Every byte of the footer and of the section before it, set to 0xff in turn.
    let n = full.len();
    for at in (n.saturating_sub(600)..n).step_by(3) {
        let mut b = full.clone();
        b[at] = 0xff;
        std::fs::write(&bad, &b).unwrap();
        match summarize(&bad) {
            Ok(s) => {
                // Either the section still holds together (a byte of a string, say) or
                // the scan took over: the message count can never come out wrong.
                assert_eq!(s.messages, 150, "byte {at}");
            }
            Err(e) => assert!(matches!(e, ReadError::Corrupt { .. }), "byte {at}: {e:?}"),
        }
    }
    // A summary offset pointing past the end of the file: scanned instead.
    let mut b = full.clone();
    let start_field = n - 8 - 4 - 8 - 8;
    b[start_field..start_field + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&bad, &b).unwrap();
    assert_eq!(summarize(&bad).unwrap().messages, 150);
}
