//! A minimal node for the graph-visibility test (tests/test_discovery_info.py): one
//! publisher on `/discovery_probe/out` and one subscription to `/discovery_probe/in`, until
//! SIGINT. Built with the default (Jazzy) and the `humble` feature, so the test can read
//! both `ros_discovery_info` Gid formats (16 and 24 bytes).

use std::time::Duration;

use feeding_msgs::std_msgs::Header;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};

fn main() {
    let mut shell = NodeShell::start_or_exit("discovery_node", "discovery_node", &[]);
    let shutdown = ShutdownFlag::install().unwrap_or_default();
    let made = shell
        .publisher::<Header>("/discovery_probe/out", &qos::default_qos())
        .and_then(|p| {
            shell
                .subscription::<Header>("/discovery_probe/in", &qos::default_qos())
                .map(|s| (p, s))
        });
    let Ok(_endpoints) = made.map_err(|e| eprintln!("discovery_node: {e}")) else {
        std::process::exit(1);
    };
    println!("ready");
    while !shutdown.requested() {
        std::thread::sleep(Duration::from_millis(50));
    }
}
