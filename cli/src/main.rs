//! `feeding`: the project's command line. `feeding bag record|play|info` records topics
//! to MCAP in rosbag2's conventions, replays them into the graph, and summarises a bag.
//! ROS arguments (`--ros-args -r ...`, `ROS_DOMAIN_ID`) work as for every node.
//! `feeding analyze` runs the paper's dataset analysis (Fisher exact tests, plots) over
//! trial records; it needs no DDS. `feeding replay` runs a recorded plate through the
//! perception stages in process and writes their outputs to an MCAP.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context as _};
use clap::{Parser, Subcommand, ValueEnum};
use feeding_analysis::report::{self as analysis_report, DEFAULT_ALPHA};
use feeding_cli::analyze as analyze_input;
use feeding_cli::bag::reader::{scan, summarize, BagMessage, BagReader, ChannelInfo, EndStatus};
use feeding_cli::bag::schedule::{Clock, Schedule, SystemClock};
use feeding_cli::bag::writer::{BagWriter, Compression, SchemaStatus};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::rosgraph_msgs::Clock as ClockMsg;
use feeding_msgs::{dds_type_name, ros_type_name};
use feeding_node_shell::names;
use feeding_node_shell::node::{Env, NodeConfig};
use feeding_node_shell::qos::{self, Durability, QosProfile, Reliability};
use feeding_node_shell::raw::{RawCdr, RawReader, RawWriter};
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{args, NodeShell};
use rustdds::mio1::{Events, Interest, Poll, Token};

mod acquire_client;

#[derive(Parser)]
#[command(name = "feeding", about = "The feeding robot's command line")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Record, replay and inspect MCAP bags (rosbag2 format).
    #[command(subcommand)]
    Bag(BagCommand),
    /// The dataset analysis: exact Fisher tests of homogeneity of success across
    /// environment, fork pitch and fork roll (Bonferroni-corrected), and success-rate plots.
    Analyze(AnalyzeArgs),
    /// A recorded plate through the perception stages (camera pairing, detection,
    /// environment classifier, SPANet) in one process, deterministically; their outputs
    /// go to an MCAP.
    Replay(ReplayArgs),
    /// Training data from recorded sessions.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// Ask the action selector for a target (`/feeding/select_target`), as
    /// `ros2 service call` would; prints the response as JSON.
    /// Send one AcquireFood goal to `/feeding/acquire_food` (as `ros2 action send_goal`
    /// would): prints each feedback and the result as JSON lines.
    Acquire {
        /// The item to take (empty: the selector chooses).
        #[arg(default_value = "")]
        item_id: String,
        /// Give up (and cancel the goal) after this many seconds.
        #[arg(long, default_value_t = 120.0)]
        timeout: f64,
        /// Cancel the goal this many seconds after it was accepted.
        #[arg(long)]
        cancel_after: Option<f64>,
        /// Cancel the goal once its feedback names this phase (taring, moving_above,
        /// approaching, skewering, lifting, checking, returning).
        #[arg(long)]
        cancel_in_phase: Option<String>,
    },
    /// Clear the plate: AcquireFood goals until no item is in view or every item in view
    /// was tried `--max-attempts-per-item` times; one line per attempt and a summary.
    /// Exit 0: the plate is clear; 5: items left; 4: a safety stop, motion failure or
    /// cancel ended it; 3: the graph did not answer.
    ClearPlate {
        /// Tries per item before it is left on the plate.
        #[arg(long, default_value_t = 3)]
        max_attempts_per_item: u32,
        /// Session limit, s.
        #[arg(long, default_value_t = 900.0)]
        timeout: f64,
        /// Limit of one goal, s.
        #[arg(long, default_value_t = 90.0)]
        goal_timeout: f64,
        /// After each attempt, wait this long (the person takes the bite) before choosing
        /// again from frames taken after it, s (simulated seconds from /clock with
        /// `--ros-args -p use_sim_time:=true`).
        #[arg(long, default_value_t = 2.5)]
        settle: f64,
        /// The plate is clear after this many scored frames in a row with no item.
        #[arg(long, default_value_t = 5)]
        empty_frames: usize,
        /// Give up when no usable perception comes for this long, s.
        #[arg(long, default_value_t = 60.0)]
        perception_timeout: f64,
        /// Write a JSON report of the session here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Write the plate (the first debug image) with the attempts marked here (PNG).
        #[arg(long)]
        image: Option<PathBuf>,
        /// Foods the person leaves on the plate, by label, comma-separated (not tried, not
        /// waited for; the action selector's leave_labels should agree). Empty: none.
        #[arg(long, default_value = "lettuce", value_delimiter = ',')]
        leave: Vec<String>,
    },
    SelectTarget {
        /// The item to take (empty: the best of all).
        #[arg(default_value = "")]
        item_id: String,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
    },
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// The recording: /feeding/rgbd frames, or the RealSense colour, depth and
    /// camera_info topics.
    file: PathBuf,
    /// Output MCAP (must not exist).
    #[arg(short, long)]
    output: PathBuf,
    /// Directory of the nodes' parameter files (camera.yaml, detection.yaml,
    /// env_classifier.yaml, spanet.yaml).
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    /// Override a node's parameter: NODE:NAME:=VALUE (e.g. spanet:model_path:=m.onnx).
    #[arg(short = 'p', long = "param")]
    params: Vec<String>,
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// One record per attempt (attempts.jsonl): the chosen item's crop as feeding-spanet
    /// made it (crops/), its box, label, environment, the action performed, the outcome
    /// and the peak force; the attempts' frames (frames/) with every box in COCO JSON
    /// (coco.json). The bags need /feeding/food_items/scored, /feeding/acquisition/target,
    /// /feeding/acquisition/trials and /feeding/rgbd (or the RealSense colour, depth and
    /// camera_info topics). Exit 0: exported (unmatched trials and cut bags listed); 1: an
    /// error (a bag without those topics, a bad card, an output directory in use).
    Export {
        /// The recorded sessions (MCAP).
        #[arg(required = true)]
        bags: Vec<PathBuf>,
        /// Output directory (created; must be new or empty).
        #[arg(short, long)]
        output: PathBuf,
        /// The model card whose crop the records hold (input size, margin, padding).
        #[arg(long, default_value = "models/spanet.card.yaml")]
        card: PathBuf,
        /// Directory of the camera's parameter file (camera.yaml), for bags with the
        /// RealSense topics.
        #[arg(long, default_value = "config")]
        config_dir: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum FormatArg {
    Table,
    Csv,
}

#[derive(clap::Args)]
struct AnalyzeArgs {
    /// Trial records: the published consolidated_successes.csv, or an MCAP bag with
    /// feeding_msgs/msg/AcquisitionTrial messages (told by the MCAP magic or `.mcap`).
    file: PathBuf,
    /// Also test this food subset (comma-separated: `apple,bell pepper,tomato`); without
    /// --group the four visual groups are then not tested. Plots show only these foods.
    #[arg(long)]
    foods: Option<String>,
    /// Test these visual groups (comma-separated: long, flat, non_flat, leafy) instead of
    /// all four.
    #[arg(long)]
    group: Option<String>,
    /// Write success-rate plots (PNG) into this directory.
    #[arg(long)]
    plot_dir: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    format: FormatArg,
    /// Family-wise significance level; the threshold is alpha / number of tests.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Fail (exit 1) when any record cannot be used, instead of analysing the rest.
    #[arg(long)]
    strict: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompressionArg {
    None,
    Zstd,
    Lz4,
}

#[derive(Subcommand)]
enum BagCommand {
    /// Record topics to an MCAP file until SIGINT (or --duration).
    Record {
        /// Output file (must not exist).
        #[arg(short, long)]
        output: PathBuf,
        /// Topics to record.
        #[arg(long, num_args = 1.., conflicts_with = "all")]
        topics: Vec<String>,
        /// Record every topic discovered.
        #[arg(short, long)]
        all: bool,
        /// Chunk compression.
        #[arg(long, value_enum, default_value = "none")]
        compression: CompressionArg,
        /// Chunk size in bytes.
        #[arg(long, default_value_t = 4 * 1024 * 1024)]
        chunk_size: u64,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Replay an MCAP file into the graph.
    Play {
        /// The bag.
        file: PathBuf,
        /// Speed factor (2.0 plays twice as fast).
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Start over at the end.
        #[arg(long = "loop")]
        looping: bool,
        /// Only these topics.
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
        /// Publish /clock (rosgraph_msgs/Clock) at this rate in Hz with the bag's time.
        #[arg(long, num_args = 0..=1, default_missing_value = "100")]
        clock: Option<f64>,
        /// Seconds to wait after creating the publishers, so subscribers can match.
        #[arg(long, default_value_t = 1.0)]
        start_delay: f64,
        /// Publish one message per Enter key on stdin instead of by time.
        #[arg(long)]
        step: bool,
    },
    /// Print topics, types, message counts and duration.
    Info {
        /// The bag.
        file: PathBuf,
    },
}

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let (own, ros) = match args::split(&argv) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("feeding: {e}");
            std::process::exit(2);
        }
    };
    let cli = match Cli::try_parse_from(std::iter::once("feeding".to_owned()).chain(own.clone())) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    let bag_command = match cli.command {
        Command::Analyze(a) => std::process::exit(analyze(&a)),
        Command::Replay(r) => std::process::exit(replay(&r)),
        Command::Dataset(DatasetCommand::Export {
            bags,
            output,
            card,
            config_dir,
        }) => std::process::exit(dataset_export(&bags, &output, &card, &config_dir)),
        Command::Acquire {
            item_id,
            timeout,
            cancel_after,
            cancel_in_phase,
        } => {
            let config = match NodeConfig::from_parts("acquire_client", &[], ros, own) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("feeding: {e}");
                    std::process::exit(e.exit_code());
                }
            };
            std::process::exit(acquire_client::acquire(
                config,
                &item_id,
                timeout,
                cancel_after,
                cancel_in_phase.as_deref(),
            ))
        }
        Command::ClearPlate {
            max_attempts_per_item,
            timeout,
            goal_timeout,
            settle,
            empty_frames,
            perception_timeout,
            report,
            image,
            leave,
        } => {
            let decls = [feeding_node_shell::ParamDecl::new(
                "use_sim_time",
                feeding_node_shell::ParamValue::Bool(false),
                "ROS 2's standard parameter: the settle after each try is timed on /clock \
                 (simulated seconds) instead of the system clock",
            )];
            let config = match NodeConfig::from_parts("clear_plate", &decls, ros, own) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("feeding: {e}");
                    std::process::exit(e.exit_code());
                }
            };
            let o = acquire_client::ClearPlateOptions {
                max_attempts_per_item,
                timeout_s: timeout,
                goal_timeout_s: goal_timeout,
                settle_s: settle,
                empty_frames,
                perception_timeout_s: perception_timeout,
                report,
                image,
                leave_labels: leave.into_iter().filter(|l| !l.trim().is_empty()).collect(),
            };
            std::process::exit(acquire_client::clear_plate(config, &o))
        }
        Command::SelectTarget { item_id, timeout } => {
            let config = match NodeConfig::from_parts("select_target_client", &[], ros, own) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("feeding: {e}");
                    std::process::exit(e.exit_code());
                }
            };
            std::process::exit(select_target(config, &item_id, timeout))
        }
        Command::Bag(b) => b,
    };
    let node_name = match &bag_command {
        BagCommand::Record { .. } => "bag_recorder",
        BagCommand::Play { .. } => "bag_player",
        BagCommand::Info { .. } => "bag_info",
    };
    let config = match NodeConfig::from_parts(node_name, &[], ros, own) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("feeding: {e}");
            std::process::exit(e.exit_code());
        }
    };
    feeding_node_shell::logging::init(
        node_name,
        config.ros_args.log_level.unwrap_or(log::LevelFilter::Info),
    );
    let shutdown = ShutdownFlag::install().unwrap_or_default();
    let result = match bag_command {
        BagCommand::Info { file } => info(&file),
        BagCommand::Record {
            output,
            topics,
            all,
            compression,
            chunk_size,
            duration,
        } => {
            let compression = match compression {
                CompressionArg::None => Compression::None,
                CompressionArg::Zstd => Compression::Zstd,
                CompressionArg::Lz4 => Compression::Lz4,
            };
            if topics.is_empty() && !all {
                eprintln!("feeding bag record: name --topics T [T ...] or --all");
                std::process::exit(2);
            }
            record(
                config,
                &shutdown,
                &output,
                &topics,
                compression,
                chunk_size,
                duration,
            )
        }
        BagCommand::Play {
            file,
            rate,
            looping,
            topics,
            clock,
            start_delay,
            step,
        } => {
            if !(rate.is_finite() && rate > 0.0) {
                eprintln!("feeding bag play: --rate must be a positive number, got {rate}");
                std::process::exit(2);
            }
            play(
                config,
                &shutdown,
                &PlayOptions {
                    file,
                    rate,
                    looping,
                    topics,
                    clock,
                    start_delay,
                    step,
                },
            )
        }
    };
    if let Err(e) = result {
        eprintln!("feeding: {e:#}");
        std::process::exit(1);
    }
}

/// Problems printed one by one before the rest are summarised.
const MAX_PROBLEMS_SHOWN: usize = 50;

/// `feeding analyze`; returns the exit code (0 done, 1 bad input, 2 bad arguments).
fn analyze(a: &AnalyzeArgs) -> i32 {
    let name = "feeding analyze";
    if !(a.alpha > 0.0 && a.alpha < 1.0) {
        eprintln!("{name}: --alpha must lie between 0 and 1, got {}", a.alpha);
        return 2;
    }
    let foods = match a
        .foods
        .as_deref()
        .map(analysis_report::parse_foods)
        .transpose()
    {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{name}: --foods: {e}");
            return 2;
        }
    };
    let groups = match a
        .group
        .as_deref()
        .map(analysis_report::parse_groups)
        .transpose()
    {
        Ok(g) => g,
        Err(e) => {
            eprintln!("{name}: --group: {e}");
            return 2;
        }
    };
    let input = match analyze_input::load(&a.file) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("{name}: {e}");
            return 1;
        }
    };
    let loaded = &input.loaded;
    let file = a.file.display();
    for p in loaded.problems.iter().take(MAX_PROBLEMS_SHOWN) {
        eprintln!("{name}: {file}: {p}; skipped");
    }
    if loaded.problems.len() > MAX_PROBLEMS_SHOWN {
        eprintln!(
            "{name}: {file}: ... and {} more unusable records",
            loaded.problems.len() - MAX_PROBLEMS_SHOWN
        );
    }
    if loaded.has_unknown_food() {
        eprintln!(
            "{name}: known foods: {}",
            feeding_analysis::trials::Food::known_names()
        );
    }
    for r in &input.remarks {
        eprintln!("{name}: {file}: {r}");
    }
    if let Err(e) = input.check_usable(&a.file) {
        eprintln!("{name}: {e}");
        return 1;
    }
    if a.strict && !loaded.problems.is_empty() {
        eprintln!(
            "{name}: {file}: {} unusable record(s) and --strict: no analysis",
            loaded.problems.len()
        );
        return 1;
    }
    let left_out: Vec<String> = loaded
        .left_out
        .iter()
        .map(|(food, n)| format!("{n} {food}"))
        .collect();
    let mut summary = format!(
        "Input: {file} ({}): {} trials",
        input.kind.name(),
        loaded.trials.len()
    );
    if !left_out.is_empty() {
        summary += &format!(
            "; left out, not one of the 16 foods: {}",
            left_out.join(", ")
        );
    }
    if !loaded.problems.is_empty() {
        summary += &format!("; {} unusable record(s) skipped", loaded.problems.len());
    }
    let subsets = analysis_report::subsets(foods.as_deref(), groups.as_deref());
    let report = match analysis_report::analyse(&loaded.trials, &subsets, a.alpha) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{name}: {e}");
            return 1;
        }
    };
    match a.format {
        FormatArg::Table => {
            println!("{summary}");
            print!("{}", analysis_report::render_table(&report));
        }
        FormatArg::Csv => {
            eprintln!("{name}: {summary}");
            print!("{}", analysis_report::render_csv(&report));
        }
    }
    if let Some(dir) = &a.plot_dir {
        let trials: Vec<_> = match &foods {
            Some(fs) => loaded
                .trials
                .iter()
                .filter(|t| fs.contains(&t.food))
                .copied()
                .collect(),
            None => loaded.trials.clone(),
        };
        match feeding_analysis::plot::write_plots(&trials, dir) {
            Ok(files) => {
                for f in files {
                    eprintln!("{name}: wrote {}", f.display());
                }
            }
            Err(e) => {
                eprintln!("{name}: plots: {e}");
                return 1;
            }
        }
    }
    0
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// `rt/camera/color/image_raw` -> `/camera/color/image_raw`; `None` for non-topics.
fn ros_topic(dds_topic: &str) -> Option<String> {
    dds_topic.strip_prefix("rt/").map(|t| format!("/{t}"))
}

fn info(file: &std::path::Path) -> anyhow::Result<()> {
    let size = std::fs::metadata(file)
        .with_context(|| format!("{}", file.display()))?
        .len();
    let summary = summarize(file)?;
    println!("Files:             {}", file.display());
    println!(
        "Bag size:          {:.1} MiB",
        size as f64 / (1024.0 * 1024.0)
    );
    println!("Storage id:        mcap");
    let (start, end) = summary.time_range.unwrap_or((0, 0));
    println!("Duration:          {:.3} s", (end - start) as f64 * 1e-9);
    if summary.time_range.is_some() {
        println!(
            "Start:             {}.{:09}",
            start / 1_000_000_000,
            start % 1_000_000_000
        );
        println!(
            "End:               {}.{:09}",
            end / 1_000_000_000,
            end % 1_000_000_000
        );
    }
    println!("Messages:          {}", summary.messages);
    println!("Topic information:");
    for c in &summary.channels {
        println!(
            "  Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
            c.topic,
            c.type_name,
            summary.counts.get(&c.id).copied().unwrap_or(0),
            c.message_encoding
        );
    }
    match summary.end {
        EndStatus::Truncated { unreadable_bytes, file_len } => println!(
            "Status:            TRUNCATED: the file ends early (the recorder did not close it); {unreadable_bytes} of {file_len} bytes at the end are unreadable"
        ),
        EndStatus::Complete => println!("Status:            complete"),
    }
    Ok(())
}

struct Subscribed {
    reader: RawReader,
    channel: u16,
    topic: String,
}

fn record(
    config: NodeConfig,
    shutdown: &ShutdownFlag,
    output: &std::path::Path,
    topics: &[String],
    compression: Compression,
    chunk_size: u64,
    duration: Option<f64>,
) -> anyhow::Result<()> {
    let wanted: BTreeSet<String> = topics.iter().map(|t| config.resolve_topic(t)).collect();
    let shell = NodeShell::with_config(config, &Env::from_process())?;
    let dp = shell.context().domain_participant();
    let mut bag = BagWriter::create(output, compression, chunk_size)?;
    let mut subs: Vec<Subscribed> = Vec::new();
    let mut known: BTreeSet<String> = BTreeSet::new();
    let mut poll = Poll::new()?;
    let mut events = Events::with_capacity(64);
    let started = Instant::now();
    let mut last_scan = Instant::now() - Duration::from_secs(1);
    let mut failure: Option<anyhow::Error> = None;
    log::info!(target: "feeding", "recording {} to {}", if wanted.is_empty() { "all topics".to_owned() } else { wanted.iter().cloned().collect::<Vec<_>>().join(" ") }, output.display());
    'outer: while !shutdown.requested() {
        if duration.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
            break;
        }
        if last_scan.elapsed() >= Duration::from_millis(100) {
            last_scan = Instant::now();
            for w in dp.discovered_writers() {
                let p = &w.publication_topic_data;
                let Some(topic) = ros_topic(&p.topic_name) else {
                    continue;
                };
                if known.contains(&topic) || (!wanted.is_empty() && !wanted.contains(&topic)) {
                    continue;
                }
                let Some(ros_type) = ros_type_name(&p.type_name) else {
                    log::warn!(target: "feeding", "topic {topic}: type {:?} is not a ROS 2 type name; not recorded", p.type_name);
                    known.insert(topic);
                    continue;
                };
                let reliable = !matches!(
                    p.reliability,
                    Some(rustdds::policy::Reliability::BestEffort)
                );
                let transient = matches!(
                    p.durability,
                    Some(rustdds::policy::Durability::TransientLocal)
                );
                let offered = QosProfile::subscription_default()
                    .reliability(if reliable {
                        qos::default_qos().reliability
                    } else {
                        Reliability::BestEffort
                    })
                    .durability(if transient {
                        Durability::TransientLocal
                    } else {
                        Durability::Volatile
                    })
                    .history(qos::History::KeepLast {
                        depth: if transient { 1 } else { 10 },
                    });
                // Deep history on our side: a burst must not overwrite what we have not written yet.
                let ours = offered
                    .clone()
                    .history(qos::History::KeepLast { depth: 200 });
                let mut reader = RawReader::new(&dp, &p.topic_name, &p.type_name, &ours)?;
                let (channel, status) =
                    bag.add_topic(&topic, &ros_type, &qos::to_rosbag2_yaml(&offered))?;
                if status == SchemaStatus::Unknown {
                    log::warn!(target: "feeding", "topic {topic}: no definition of {ros_type} is known; recorded with an empty schema");
                }
                poll.registry()
                    .register(reader.source(), Token(subs.len()), Interest::READABLE)?;
                log::info!(target: "feeding", "recording {topic} ({ros_type}, {})", if reliable { "reliable" } else { "best effort" });
                known.insert(topic.clone());
                subs.push(Subscribed {
                    reader,
                    channel,
                    topic,
                });
            }
        }
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(50),
        )?;
        // Drain every reader, whichever woke us: cheap, and no sample waits for its own event.
        for s in &subs {
            loop {
                match s.reader.take() {
                    Ok(Some((RawCdr(data), source_ns))) => {
                        let log_time = now_ns();
                        let publish_time = source_ns.map_or(log_time, |t| t.max(0) as u64);
                        if let Err(e) = bag.write(s.channel, log_time, publish_time, &data) {
                            failure = Some(
                                anyhow::Error::new(e).context(format!("recording {}", s.topic)),
                            );
                            break 'outer;
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        log::error!(target: "feeding", "{}: {e}", s.topic);
                        break;
                    }
                }
            }
        }
    }
    let messages = bag.messages();
    if let Some(e) = failure {
        // Close what can be closed: chunks written so far stay readable either way.
        let _ = bag.finish();
        return Err(e.context(format!(
            "recording stopped after {messages} messages; the bag up to there is readable"
        )));
    }
    bag.finish()?;
    log::info!(target: "feeding", "recorded {messages} messages on {} topics to {}", subs.len(), output.display());
    Ok(())
}

struct PlayOptions {
    file: PathBuf,
    rate: f64,
    looping: bool,
    topics: Vec<String>,
    clock: Option<f64>,
    start_delay: f64,
    step: bool,
}

/// A topic's replay thread: writes each message at its due time, so a slow write of one
/// large message never delays another topic's.
struct TopicPlayer {
    tx: crossbeam_channel::Sender<(Instant, RawCdr, u32)>,
    thread: std::thread::JoinHandle<u64>,
}

fn spawn_topic_player(
    writer: RawWriter,
    topic: String,
    shutdown: ShutdownFlag,
) -> anyhow::Result<TopicPlayer> {
    let (tx, rx) = crossbeam_channel::bounded::<(Instant, RawCdr, u32)>(8);
    let name = format!("play:{topic}");
    let thread = std::thread::Builder::new()
        .name(name.chars().take(15).collect())
        .spawn(move || {
            let clock = SystemClock;
            let mut failed = 0u64;
            for (due, data, seq) in rx {
                while clock.now() < due && !shutdown.requested() {
                    clock.sleep_until((clock.now() + Duration::from_millis(20)).min(due));
                }
                if shutdown.requested() {
                    break;
                }
                if let Err(e) = writer.write(data) {
                    failed += 1;
                    log::error!(target: "feeding", "{topic} message {seq} not replayed: {e}");
                }
            }
            // Leaving drops the writer: first let reliable subscribers take the last samples.
            if !shutdown.requested() && !writer.wait_for_acknowledgments(Duration::from_secs(3)) {
                log::warn!(target: "feeding", "{topic}: the last messages were not acknowledged by every subscriber within 3 s");
            }
            failed
        })?;
    Ok(TopicPlayer { tx, thread })
}

fn play(config: NodeConfig, shutdown: &ShutdownFlag, o: &PlayOptions) -> anyhow::Result<()> {
    let wanted: BTreeSet<String> = o.topics.iter().map(|t| config.resolve_topic(t)).collect();
    // Remappings apply to replayed topics as to any publisher.
    let remap = config.clone();
    // Read the file once before any DDS exists: it must be an MCAP, and every publisher
    // is created before the first message so subscribers match in time.
    let summary = scan(&o.file)?;
    let mut shell = NodeShell::with_config(config, &Env::from_process())?;
    let dp = shell.context().domain_participant();
    let clock_pub = match o.clock {
        Some(hz) if hz > 0.0 && hz.is_finite() => Some((
            shell.publisher::<ClockMsg>(names::CLOCK, &qos::reliable(1))?,
            Duration::from_secs_f64(1.0 / hz),
        )),
        Some(hz) => bail!("--clock rate must be positive, got {hz}"),
        None => None,
    };
    let mut players: BTreeMap<u16, TopicPlayer> = BTreeMap::new();
    for c in &summary.channels {
        if let Some(w) = make_writer(&dp, &remap, &wanted, c)? {
            players.insert(
                c.id,
                spawn_topic_player(w, c.topic.clone(), shutdown.clone())?,
            );
        }
    }
    log::info!(target: "feeding", "{}: {} messages on {} topics, replaying {} topics", o.file.display(), summary.messages, summary.channels.len(), players.len());
    let clock = SystemClock;
    clock.sleep_until(Instant::now() + Duration::from_secs_f64(o.start_delay.max(0.0)));
    // /clock: the bag time of the current pass, from its own thread.
    let bag_clock: std::sync::Arc<std::sync::Mutex<Option<Schedule>>> = Default::default();
    let done = ShutdownFlag::manual();
    let clock_thread = match clock_pub {
        Some((publisher, period)) => {
            let (bag_clock, done, shutdown) = (bag_clock.clone(), done.clone(), shutdown.clone());
            Some(
                std::thread::Builder::new()
                    .name("clock".into())
                    .spawn(move || {
                        while !done.requested() && !shutdown.requested() {
                            let now_bag = bag_clock
                                .lock()
                                .ok()
                                .and_then(|s| s.map(|s| s.bag_time(Instant::now())));
                            if let Some(t) = now_bag {
                                if let Err(e) = publisher.publish(ClockMsg {
                                    clock: Time::from_nanos(t as i64),
                                }) {
                                    log::error!(target: "feeding", "/clock: {e:?}");
                                }
                            }
                            std::thread::sleep(period);
                        }
                    })?,
            )
        }
        None => None,
    };
    let stdin = std::io::stdin();
    let mut queued = 0u64;
    'passes: loop {
        let mut reader = BagReader::open(&o.file)?;
        let mut schedule: Option<Schedule> = None;
        while let Some(next) = reader.next_message() {
            if shutdown.requested() {
                break 'passes;
            }
            let m: BagMessage = next?;
            let Some(player) = players.get(&m.channel.id) else {
                continue;
            };
            let sched = *schedule.get_or_insert_with(|| {
                let s = Schedule::new(m.log_time, clock.now(), o.rate);
                if let Ok(mut b) = bag_clock.lock() {
                    *b = Some(s);
                }
                s
            });
            let due = if o.step {
                eprintln!(
                    "[{queued}] {} ({} bytes): press Enter",
                    m.channel.topic,
                    m.data.len()
                );
                let mut line = String::new();
                if stdin.read_line(&mut line)? == 0 {
                    break 'passes;
                }
                clock.now()
            } else {
                sched.due(m.log_time)
            };
            if player
                .tx
                .send((due, RawCdr(m.data.to_vec()), m.sequence))
                .is_err()
            {
                bail!("the replay thread of {} stopped", m.channel.topic);
            }
            queued += 1;
        }
        if let Some(EndStatus::Truncated {
            unreadable_bytes,
            file_len,
        }) = reader.end_status()
        {
            log::warn!(target: "feeding",
                "{} is truncated (the recorder did not close it): replayed every complete message; {unreadable_bytes} of {file_len} bytes at the end are unreadable",
                o.file.display());
        }
        if !o.looping {
            break;
        }
    }
    let mut failed = 0;
    for (_, p) in players {
        drop(p.tx);
        failed += p.thread.join().unwrap_or(0);
    }
    done.request();
    if let Some(t) = clock_thread {
        let _ = t.join();
    }
    log::info!(target: "feeding", "replayed {} messages{}", queued - failed, if failed > 0 { format!(", {failed} could not be sent") } else { String::new() });
    // Give reliable readers a moment to acknowledge the last samples before the participant goes.
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}

fn make_writer(
    dp: &rustdds::DomainParticipant,
    config: &NodeConfig,
    wanted: &BTreeSet<String>,
    c: &ChannelInfo,
) -> anyhow::Result<Option<RawWriter>> {
    if !wanted.is_empty() && !wanted.contains(&c.topic) {
        return Ok(None);
    }
    if c.message_encoding != "cdr" {
        log::warn!(target: "feeding", "{}: message encoding {:?} is not cdr; not replayed", c.topic, c.message_encoding);
        return Ok(None);
    }
    let topic = config.resolve_topic(&c.topic);
    let qos = c
        .qos_yaml
        .as_deref()
        .and_then(qos::from_rosbag2_yaml)
        .unwrap_or_else(qos::default_qos);
    // Keep a deep history so a paced replay never overwrites an unsent sample.
    let qos = match qos.durability {
        Durability::TransientLocal => qos,
        Durability::Volatile => qos.history(qos::History::KeepLast { depth: 50 }),
    };
    let dds_topic = format!("rt{topic}");
    let w = RawWriter::new(dp, &dds_topic, &dds_type_name(&c.type_name), &qos)?;
    log::info!(target: "feeding", "replaying {} as {topic} ({})", c.topic, c.type_name);
    Ok(Some(w))
}

/// `feeding replay`: exit code 0 when every frame went through, 1 on an error.
fn replay(a: &ReplayArgs) -> i32 {
    use feeding_cli::replay::{self, ReplayConfig};
    let mut cfg = ReplayConfig::from_config_dir(&a.config_dir);
    for p in &a.params {
        let parsed = p
            .split_once(':')
            .and_then(|(node, rest)| rest.split_once(":=").map(|(k, v)| (node, k, v)));
        match parsed {
            Some((node, k, v)) if !node.is_empty() && !k.is_empty() => {
                cfg.overrides
                    .push((node.to_owned(), k.to_owned(), v.to_owned()))
            }
            _ => {
                eprintln!("feeding replay: --param {p:?} is not NODE:NAME:=VALUE");
                return 2;
            }
        }
    }
    match replay::replay(&a.file, &a.output, &cfg) {
        Ok(s) => {
            println!(
                "{} frames, {} items scored, {} left unscored, {} dropped, {} messages written to {}",
                s.frames,
                s.items_scored,
                s.items_unscored,
                s.dropped_count,
                s.messages_written,
                a.output.display()
            );
            for d in &s.dropped {
                println!("  dropped: {d}");
            }
            0
        }
        Err(e) => {
            eprintln!("feeding replay: {e}");
            1
        }
    }
}

/// `feeding dataset export`: exit 0 when exported, 1 on an error.
fn dataset_export(bags: &[PathBuf], output: &Path, card: &Path, config_dir: &Path) -> i32 {
    use feeding_cli::dataset;
    use feeding_cli::replay::ReplayConfig;
    let frames = ReplayConfig::from_config_dir(config_dir);
    match dataset::export(bags, output, card, &frames) {
        Ok(s) => {
            println!(
                "{} of {} trials exported ({} frames) to {}",
                s.records,
                s.trials,
                s.frames,
                output.display()
            );
            for u in &s.unmatched {
                println!("  not exported: {u}");
            }
            for t in &s.truncated {
                println!("  {t}");
            }
            for d in &s.undecodable {
                println!("  undecodable: {d}");
            }
            0
        }
        Err(e) => {
            eprintln!("feeding dataset export: {e}");
            1
        }
    }
}

/// `feeding select-target`: one request to the action selector; exit 0 with a target, 1
/// when the selector refused (its reason printed), 3 when no answer came in time.
fn select_target(config: NodeConfig, item_id: &str, timeout_s: f64) -> i32 {
    use feeding_msgs::feeding::{SelectTargetRequest, SelectTargetResponse};
    use feeding_node_shell::node::Wire;
    feeding_node_shell::logging::init(
        "select_target_client",
        config.ros_args.log_level.unwrap_or(log::LevelFilter::Warn),
    );
    let mut shell = match NodeShell::with_config(config, &Env::from_process()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("feeding select-target: {e}");
            return e.exit_code();
        }
    };
    let client = match shell.client::<SelectTargetRequest, SelectTargetResponse>(
        names::SELECT_TARGET,
        "feeding_msgs/srv/SelectTarget",
    ) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("feeding select-target: {e}");
            return 1;
        }
    };
    let req = SelectTargetRequest {
        item_id: item_id.to_owned(),
    };
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s.max(0.1));
    // Discovery on this host takes well under a second; a request sent before the server
    // matched is lost, so it is sent again (once a second) until an answer comes.
    std::thread::sleep(Duration::from_millis(800));
    while Instant::now() < deadline {
        let id = match client.send_request(Wire(req.clone())) {
            Ok(id) => id,
            Err(e) => {
                eprintln!("feeding select-target: cannot send the request: {e:?}");
                return 1;
            }
        };
        let resend = Instant::now() + Duration::from_secs(1);
        while Instant::now() < resend.min(deadline) {
            match client.receive_response() {
                Ok(Some((rid, Wire(resp)))) if rid == id => {
                    print_target(&resp);
                    return if resp.success { 0 } else { 1 };
                }
                Ok(_) => std::thread::sleep(Duration::from_millis(5)),
                Err(e) => {
                    eprintln!("feeding select-target: response does not decode: {e:?}");
                    return 1;
                }
            }
        }
    }
    eprintln!("feeding select-target: no answer from /feeding/select_target within {timeout_s} s");
    3
}

fn print_target(r: &feeding_msgs::feeding::SelectTargetResponse) {
    let t = &r.target;
    let p = &t.food_pose.position;
    let q = &t.food_pose.orientation;
    println!(
        "{{\"success\": {}, \"message\": {:?}, \"item_id\": {:?}, \"action\": {}, \"expected_success\": {}, \"skewer_force_n\": {}, \"frame_id\": {:?}, \"stamp\": [{}, {}], \"position\": [{}, {}, {}], \"orientation\": [{}, {}, {}, {}]}}",
        r.success, r.message, t.item_id, t.action, t.expected_success, t.skewer_force_n,
        t.header.frame_id, t.header.stamp.sec, t.header.stamp.nanosec, p.x, p.y, p.z, q.x, q.y, q.z, q.w
    );
}
