//! `feeding analyze`'s input: a bag written by the bag writer with AcquisitionTrial
//! messages (CDR encoded by hand here, independently of the decoder) is read by content,
//! whatever its name; bad messages and other topics are reported, not fatal.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_analysis::trials::{Environment, Food};
use feeding_cli::analyze::{detect, load, InputError, InputKind};
use feeding_cli::bag::writer::{BagWriter, Compression, SchemaStatus};

/// feeding_msgs/msg/AcquisitionTrial as first defined (before `item_id` and
/// `decided_by`: bags recorded then are still read) as little-endian plain CDR, with its
/// header.
fn trial_cdr(food: &str, environment: u8, action: u8, success: bool) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(17i32.to_le_bytes()); // stamp.sec
    b.extend(5u32.to_le_bytes()); // stamp.nanosec
    b.extend((food.len() as u32 + 1).to_le_bytes());
    b.extend(food.as_bytes());
    b.push(0);
    b.extend([environment, action, u8::from(success)]);
    while b.len() % 4 != 0 {
        b.push(0);
    }
    b.extend(12.5f32.to_le_bytes());
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    out.extend(b);
    out
}

/// The same in today's definition, with `item_id` and `decided_by`.
fn trial_cdr_v2(
    food: &str,
    environment: u8,
    action: u8,
    success: bool,
    item_id: &str,
    decided_by: u8,
) -> Vec<u8> {
    let mut out = trial_cdr(food, environment, action, success);
    out.extend((item_id.len() as u32 + 1).to_le_bytes());
    out.extend(item_id.as_bytes());
    out.push(0);
    out.push(decided_by);
    out
}

#[test]
fn bag_of_trials_is_read_by_content() {
    let dir = tempfile::tempdir().unwrap();
    // A misleading extension: the MCAP magic decides.
    let path = dir.path().join("trials.csv");
    let mut w = BagWriter::create(&path, Compression::Zstd, 256).unwrap();
    let (trials, status) = w
        .add_topic(
            "/feeding/acquisition_trials",
            "feeding_msgs/msg/AcquisitionTrial",
            "",
        )
        .unwrap();
    assert_eq!(status, SchemaStatus::Known);
    let (other, _) = w
        .add_topic("/rosout_like", "vendor_msgs/msg/Thing", "")
        .unwrap();
    let msgs = [
        trial_cdr("bell pepper", 2, 3, true),
        trial_cdr("kale", 3, 0, false),
        trial_cdr("durian", 1, 0, true),
        trial_cdr_v2("apple", 1, 4, true, "item-4", 0),
        vec![0x00, 0x01, 0x00],
        // The person said the apple was missed: its outcome changes, no trial is added.
        trial_cdr_v2("apple", 1, 4, false, "item-4", 1),
    ];
    for (i, m) in msgs.iter().enumerate() {
        w.write(trials, 1000 + i as u64, 1000 + i as u64, m)
            .unwrap();
        w.write(other, 1000 + i as u64, 1000 + i as u64, &[0, 1, 0, 0, 9])
            .unwrap();
    }
    w.finish().unwrap();

    assert_eq!(detect(&path).unwrap(), InputKind::Mcap);
    let input = load(&path).unwrap();
    input.check_usable(&path).unwrap();
    let l = &input.loaded;
    assert_eq!(l.trials.len(), 3);
    assert_eq!(l.trials[0].food, Food::BellPepper);
    assert_eq!(l.trials[0].environment, Environment::Wall);
    assert_eq!(l.trials[0].action.name(), "TV90");
    assert!(l.trials[0].success);
    assert_eq!(l.trials[1].environment, Environment::Stack);
    assert!(!l.trials[1].success);
    assert_eq!(l.trials[2].action.name(), "TA0");
    assert!(
        !l.trials[2].success,
        "the person's verdict replaced the force check's"
    );
    let problems: Vec<String> = l.problems.iter().map(|p| p.to_string()).collect();
    assert_eq!(
        problems[0], "trial message 3: unknown food \"durian\"",
        "{problems:?}"
    );
    assert!(problems[1].starts_with("trial message 5: cannot decode"));
    assert!(
        input
            .remarks
            .iter()
            .any(|r| r.contains("6 message(s) of other types ignored")),
        "{:?}",
        input.remarks
    );
}

#[test]
fn csv_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.txt");
    std::fs::write(&csv, "vertical_skewer_wall+tomato-angle-90-trial-0, 0\n").unwrap();
    assert_eq!(detect(&csv).unwrap(), InputKind::Csv);
    let input = load(&csv).unwrap();
    assert_eq!(input.loaded.trials[0].food, Food::CherryTomato);

    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let e = load(&empty).unwrap().check_usable(&empty).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");

    let missing = dir.path().join("missing.csv");
    assert!(matches!(load(&missing), Err(InputError::Io { .. })));

    let fake = dir.path().join("fake.mcap");
    std::fs::write(&fake, "not a bag").unwrap();
    assert!(matches!(load(&fake), Err(InputError::Bag(_))));

    let other = dir.path().join("other.mcap");
    let mut w = BagWriter::create(&other, Compression::None, 4096).unwrap();
    let (ch, _) = w.add_topic("/x", "std_msgs/msg/String", "").unwrap();
    w.write(ch, 1, 1, &[0, 1, 0, 0, 1, 0, 0, 0, 0]).unwrap();
    w.finish().unwrap();
    let e = load(&other).unwrap_err();
    assert!(matches!(e, InputError::NoTrialMessages { .. }), "{e}");
    assert!(e.to_string().contains("/x (std_msgs/msg/String)"), "{e}");
}
