//! The fuzz targets of the feeding stack, as plain functions over bytes.
//!
//! Each `pub fn` takes arbitrary bytes and must return normally: an error from the code
//! under test is fine, a panic, an abort, an endless loop or an allocation sized by a
//! length in the input is a bug. `../fuzz` runs them under libFuzzer (`cargo +nightly fuzz
//! run <target>`); `tests/corpus.rs` replays the committed corpus and every regression
//! input through them in a normal `cargo test`.
//!
//! The node shell's command line and parameter files ([`args`], [`params`]) and the CLI's
//! MCAP reader and writer ([`bag_reader`], [`bag_writer`]) are compiled in from their crates' own source files
//! (`#[path]`), so the fuzz build (nightly, sanitizers, its own target directory) does not
//! have to build DDS, OpenCV and ONNX Runtime, which those crates also depend on. It is the
//! same code: a fix goes into `node_shell/src` or `cli/src/bag`, and is fuzzed here.

use std::fmt::Debug;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use feeding_msgs::{cdr, msgdef};
use serde::de::DeserializeOwned;
use serde::Serialize;

#[path = "../../node_shell/src/args.rs"]
pub mod args;
#[path = "../../node_shell/src/params.rs"]
pub mod params;

/// A ROS 2 profile's metadata key for the publisher QoS of a channel (as in
/// `cli/src/bag/mod.rs`; the bag reader and writer name it as `super::QOS_METADATA_KEY`).
pub const QOS_METADATA_KEY: &str = "offered_qos_profiles";

/// The CLI's MCAP reader, `cli/src/bag/reader.rs`.
#[path = "../../cli/src/bag/reader.rs"]
pub mod bag_reader;
/// The CLI's MCAP writer, `cli/src/bag/writer.rs`.
#[path = "../../cli/src/bag/writer.rs"]
pub mod bag_writer;

use params::{ParamDecl, ParamValue, Params};

/// A fuzz target: arbitrary bytes in, must return normally.
pub type Target = fn(&[u8]);

/// The targets, by the name of their `fuzz/fuzz_targets/<name>.rs` and corpus directory.
pub const TARGETS: &[(&str, Target)] = &[
    ("cdr_messages", cdr_messages),
    ("msg_definitions", msg_definitions),
    ("params_file", params_file),
    ("ros_args", ros_args),
    ("mcap_bag", mcap_bag),
    ("trials_csv", trials_csv),
];

/// An invariant of a target does not hold: the fuzzer's signal (a panic) with the reason.
#[allow(clippy::panic)]
fn violated(what: &str) -> ! {
    panic!("fuzz invariant violated: {what}")
}

/// The message types the nodes subscribe to (and the service/action requests they
/// serve), selected by the first input byte modulo their number.
pub const CDR_TYPES: &[&str] = &[
    "feeding_msgs/msg/RgbdFrame",
    "feeding_msgs/msg/FoodItemArray",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/WrenchStamped",
    "feeding_msgs/msg/AcquisitionTrial",
    "rosgraph_msgs/msg/Clock",
    "feeding_msgs/srv/SelectTarget_Request",
    "feeding_msgs/msg/AcquisitionTarget",
    "feeding_msgs/action/AcquireFood_Goal",
];

/// CDR decoding: the first byte picks the type from [`CDR_TYPES`], the rest is a whole
/// message (encapsulation header and body). What decodes must encode, and decode again to
/// an equal value (bit for bit on the wire, so NaN payloads count too).
pub fn cdr_messages(data: &[u8]) {
    let Some((&selector, message)) = data.split_first() else {
        return;
    };
    decode_as_type(CDR_TYPES[usize::from(selector) % CDR_TYPES.len()], message);
}

/// Decodes `message` as the ROS type `type_name` (one of [`CDR_TYPES`]) and checks the round
/// trip; other type names are ignored.
pub fn decode_as_type(type_name: &str, message: &[u8]) {
    use feeding_msgs::{feeding, geometry_msgs, rosgraph_msgs, sensor_msgs};
    match type_name {
        "feeding_msgs/msg/RgbdFrame" => round_trip::<feeding::RgbdFrame>(message),
        "feeding_msgs/msg/FoodItemArray" => round_trip::<feeding::FoodItemArray>(message),
        "sensor_msgs/msg/Image" => round_trip::<sensor_msgs::Image>(message),
        "sensor_msgs/msg/CompressedImage" => round_trip::<sensor_msgs::CompressedImage>(message),
        "sensor_msgs/msg/CameraInfo" => round_trip::<sensor_msgs::CameraInfo>(message),
        "sensor_msgs/msg/JointState" => round_trip::<sensor_msgs::JointState>(message),
        "geometry_msgs/msg/WrenchStamped" => round_trip::<geometry_msgs::WrenchStamped>(message),
        "feeding_msgs/msg/AcquisitionTrial" => round_trip::<feeding::AcquisitionTrial>(message),
        "rosgraph_msgs/msg/Clock" => round_trip::<rosgraph_msgs::Clock>(message),
        "feeding_msgs/srv/SelectTarget_Request" => {
            round_trip::<feeding::SelectTargetRequest>(message)
        }
        "feeding_msgs/msg/AcquisitionTarget" => round_trip::<feeding::AcquisitionTarget>(message),
        "feeding_msgs/action/AcquireFood_Goal" => round_trip::<feeding::AcquireFoodGoal>(message),
        _ => {}
    }
}

fn round_trip<T: DeserializeOwned + Serialize + PartialEq + Debug>(message: &[u8]) {
    let Ok(first) = cdr::decode::<T>(message) else {
        return;
    };
    let Ok(bytes) = cdr::encode(&first) else {
        violated("a decoded message does not encode")
    };
    let second = match cdr::decode::<T>(&bytes) {
        Ok(v) => v,
        Err(e) => violated(&format!("a re-encoded message does not decode: {e}")),
    };
    let Ok(again) = cdr::encode(&second) else {
        violated("a twice-decoded message does not encode")
    };
    if again != bytes {
        violated("encode(decode(encode(m))) differs from encode(m)");
    }
    // NaN != NaN: compare values only when the message equals itself.
    #[allow(clippy::eq_op)]
    let comparable = first == first;
    if comparable && first != second {
        violated(&format!("decode(encode(m)) != m: {first:?} vs {second:?}"));
    }
}

/// The `.msg`/`.srv`/`.action` parser on the text (non-UTF-8 bytes replaced).
pub fn msg_definitions(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut sink = String::new();
    if let Ok(spec) = msgdef::parse_msg(&text, "feeding_msgs") {
        for t in spec.dependencies() {
            let _ = write!(sink, "{t} {} {}", t.full_name(), t.short_name());
        }
        let _ = write!(sink, "{spec:?}");
    }
    if let Ok(spec) = msgdef::parse_service(&text, "feeding_msgs") {
        let _ = write!(sink, "{spec:?}");
    }
    if let Ok(spec) = msgdef::parse_action(&text, "feeding_msgs") {
        let _ = write!(sink, "{spec:?}");
    }
    for line in text.lines().take(64) {
        if let Some(t) = msgdef::TypeRef::parse(line.trim()) {
            let _ = write!(sink, "{t}");
        }
    }
}

/// Parameters of every type, with and without ranges, as the nodes declare them (names
/// from `config/*.yaml`, so the seed files get past the name check).
fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("sync_slop_ms", ParamValue::Double(0.0), "d").range(0.0, 1000.0),
        ParamDecl::new("queue_size", ParamValue::Integer(5), "i").range(1.0, 100.0),
        ParamDecl::new("max_rate_hz", ParamValue::Double(0.0), "d"),
        ParamDecl::new("input_qos", ParamValue::String("sensor_data".into()), "s"),
        ParamDecl::new("use_sim_time", ParamValue::Bool(false), "b"),
        ParamDecl::new("names", ParamValue::StringArray(vec![]), "sa"),
        ParamDecl::new("values", ParamValue::DoubleArray(vec![1.0]), "da").range(-1.0, 1.0),
        ParamDecl::new("counts", ParamValue::IntegerArray(vec![1]), "ia"),
        ParamDecl::new("flags", ParamValue::BoolArray(vec![true]), "ba"),
        ParamDecl::new("limits.force_n", ParamValue::Double(10.0), "nested").range(0.0, 50.0),
    ]
}

/// The node names tried against a parameter file: `(namespace, node)`.
const NODES: &[(&str, &str)] = &[
    ("/", "camera"),
    ("/feeding", "detection"),
    ("", "spanet"),
    ("/", "action_selector"),
];

/// Reads every resolved value back through its typed getter.
fn read_back(p: &Params) {
    for (name, value) in p.all() {
        let _ = value.to_string();
        let _ = match value {
            ParamValue::Bool(_) => p.bool(name).map(|_| ()),
            ParamValue::Integer(_) => p.i64(name).map(|_| ()),
            ParamValue::Double(_) => p.f64(name).map(|_| ()),
            ParamValue::String(_) => p.string(name).map(|_| ()),
            ParamValue::StringArray(_) => p.strings(name).map(|_| ()),
            ParamValue::DoubleArray(_) => p.f64s(name).map(|_| ()),
            _ => Ok(()),
        };
    }
}

/// A ROS 2 parameter file (the bytes as the file; they need not be UTF-8), resolved for a
/// few node names; and each of its first lines as a `-p` value.
pub fn params_file(data: &[u8]) {
    let Some(file) = TempFile::new("params.yaml", data) else {
        return;
    };
    let decls = decls();
    for (ns, node) in NODES {
        match Params::resolve(ns, node, &decls, &[file.path().to_owned()], &[]) {
            Ok(p) => read_back(&p),
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
    for line in String::from_utf8_lossy(data).lines().take(16) {
        let _ = ParamValue::parse_cli(line).to_string();
    }
}

/// A command line: the bytes split at NUL into arguments (non-UTF-8 replaced), through
/// `--ros-args` parsing, then its `-p` values resolved against the declarations (its
/// `--params-file` paths are not opened: they would name any file on the machine).
pub fn ros_args(data: &[u8]) {
    let argv: Vec<String> = data
        .split(|&b| b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let (_own, ros) = match args::split(&argv) {
        Ok(r) => r,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    let ns = ros.namespace.as_deref().unwrap_or("/");
    let node = ros.node_name.as_deref().unwrap_or("camera");
    match Params::resolve(ns, node, &decls(), &[], &ros.params) {
        Ok(p) => read_back(&p),
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// The MCAP reader on the bytes as a file: `scan`, `summarize` (the summary section that
/// `feeding bag info` reads) and the info text, then
/// every message read and decoded as its channel's type (what `bag play` and `feeding
/// analyze` do with them).
pub fn mcap_bag(data: &[u8]) {
    use bag_reader::{complete_prefix_len, scan, summarize, BagReader, EndStatus};
    let Some(file) = TempFile::new("bag.mcap", data) else {
        return;
    };
    let path = file.path();
    let _ = complete_prefix_len(path);
    for summary in [scan(path), summarize(path)] {
        match summary {
            Ok(summary) => {
                let _ = info_text(path, data.len(), &summary);
            }
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
    let Ok(mut reader) = BagReader::open(path) else {
        return;
    };
    let mut trials = feeding_analysis::msg::TrialCollector::new();
    while let Some(m) = reader.next_message() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                let _ = e.to_string();
                break;
            }
        };
        if m.channel.message_encoding == "cdr" {
            decode_as_type(&m.channel.type_name, &m.data);
            if m.channel.type_name == "feeding_msgs/msg/AcquisitionTrial" {
                trials.add_cdr(&m.data);
            }
        }
    }
    if let Some(EndStatus::Truncated {
        unreadable_bytes,
        file_len,
    }) = reader.end_status()
    {
        if unreadable_bytes > file_len {
            violated("more unreadable bytes than the file has");
        }
    }
    let loaded = trials.finish();
    let _ = loaded.check_usable();
}

/// What `feeding bag info` prints (cli/src/main.rs `info`), as text.
fn info_text(path: &Path, size: usize, summary: &bag_reader::BagSummary) -> String {
    use bag_reader::EndStatus;
    let mut s = String::new();
    let _ = writeln!(s, "Files:             {}", path.display());
    let _ = writeln!(
        s,
        "Bag size:          {:.1} MiB",
        size as f64 / (1024.0 * 1024.0)
    );
    let (start, end) = summary.time_range.unwrap_or((0, 0));
    let Some(duration) = end.checked_sub(start) else {
        violated("time range ends before it starts")
    };
    let _ = writeln!(s, "Duration:          {:.3} s", duration as f64 * 1e-9);
    let _ = writeln!(
        s,
        "Start:             {}.{:09}",
        start / 1_000_000_000,
        start % 1_000_000_000
    );
    let _ = writeln!(s, "Messages:          {}", summary.messages);
    for c in &summary.channels {
        let _ = writeln!(
            s,
            "  Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
            c.topic,
            c.type_name,
            summary.counts.get(&c.id).copied().unwrap_or(0),
            c.message_encoding
        );
    }
    if let EndStatus::Truncated {
        unreadable_bytes,
        file_len,
    } = summary.end
    {
        let _ = writeln!(s, "TRUNCATED {unreadable_bytes} of {file_len}");
    }
    s
}

/// The trials file of `feeding analyze` (CSV text), then the analysis it feeds: the
/// homogeneity tests over all foods and the groups, as a table and as CSV.
pub fn trials_csv(data: &[u8]) {
    use feeding_analysis::report;
    let loaded = feeding_analysis::csv::parse_trials_csv(data);
    for p in loaded.problems.iter().take(32) {
        let _ = p.to_string();
    }
    let _ = loaded.has_unknown_food();
    if loaded.check_usable().is_err() {
        return;
    }
    let subsets = report::subsets(None, None);
    if let Ok(r) = report::analyse(&loaded.trials, &subsets, 0.05) {
        let _ = report::render_table(&r);
        let _ = report::render_csv(&r);
    }
}

/// A file under the system temporary directory, unique to this process and call, removed
/// when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(name: &str, bytes: &[u8]) -> Option<Self> {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let path =
            std::env::temp_dir().join(format!("feeding-fuzz-{}-{n}-{name}", std::process::id()));
        std::fs::write(&path, bytes).ok()?;
        Some(Self(path))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
