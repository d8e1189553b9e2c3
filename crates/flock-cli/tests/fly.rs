//! `flock fly` end to end: a real-time flight against emulated vehicles on
//! 127.0.0.1, and the refusals and faults it reports.

// Test helpers fail loudly on a broken fixture.
#![allow(clippy::unwrap_used, clippy::panic)]

use std::net::UdpSocket;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use flock_mavlink::{Emulator, EmulatorConfig};

fn flock(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flock"))
        .args(args)
        .output()
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn flies_an_emulated_vehicle_in_real_time() {
    let scenario = flock_sim::load("quad_pf").unwrap();
    let mut config = EmulatorConfig::for_agent(&scenario, 0, None).unwrap();
    // Real time on a shared machine: a stalled process must not read as a
    // lost setpoint stream or lost telemetry (flock-mavlink tests those).
    config.offboard_loss_timeout = 5.0;
    let mut emulator = Emulator::new(config).unwrap();
    let vehicle = format!("1=udp:{}", emulator.local_addr());
    let stop = AtomicBool::new(false);
    let (out, climbed) = std::thread::scope(|scope| {
        let runner = scope.spawn(|| {
            emulator.run_realtime(&stop, Duration::from_secs(20));
            -emulator.state().position.z
        });
        let out = flock(&[
            "fly",
            "quad_pf",
            "--vehicle",
            &vehicle,
            "--arm",
            "--duration",
            "1.5",
            "--telemetry-timeout",
            "5",
        ]);
        stop.store(true, Ordering::Relaxed);
        (out, runner.join().unwrap())
    });
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    assert!(
        stdout.starts_with("flying quad_pf (1.5 s): 1=udpout:127.0.0.1:"),
        "{stdout}"
    );
    for line in [
        "agent 1: connected to system 1 (PX4)",
        "agent 1: requested offboard mode (attempt 1)",
        "agent 1: requested arming (attempt 1)",
        "agent 1: armed and in offboard mode, the law is flying it",
        "agent 1: flight time over, setpoints stopped",
        "done: every vehicle flew its 1.5 s",
    ] {
        assert!(stdout.contains(line), "missing {line:?} in\n{stdout}");
    }
    assert!(climbed > 0.3, "climbed {climbed} m");
}

#[test]
fn refuses_what_it_cannot_fly() {
    let cases: [(&[&str], &str); 4] = [
        (
            &["fly", "unicycle_pf", "--vehicle", "1=udp:127.0.0.1:9"],
            "cannot fly: vehicle = \"unicycle\" cannot fly over MAVLink",
        ),
        (
            &[
                "fly",
                "quad_pf",
                "--vehicle",
                "1=udp:127.0.0.1:9",
                "--geofence",
                "5",
            ],
            "is outside the geofence radius 5 m",
        ),
        (
            &["fly", "quad_pf", "--vehicle", "2=udp:127.0.0.1:9"],
            "agent 2 is not in the scenario",
        ),
        (
            &["fly", "no_such_scenario", "--vehicle", "1=udp:127.0.0.1:9"],
            "no_such_scenario",
        ),
    ];
    for (args, message) in cases {
        let out = flock(args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(message),
            "{args:?}: {stderr}"
        );
    }
    // Malformed vehicles are usage errors.
    for bad in [
        "udp:127.0.0.1:9",
        "1=tcp:127.0.0.1:5760",
        "0=udp:127.0.0.1:9",
    ] {
        let out = flock(&["fly", "quad_pf", "--vehicle", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", text(&out.stderr));
    }
}

#[test]
fn a_silent_vehicle_is_a_fault_with_a_reason() {
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let vehicle = format!("1=udp:{}", silent.local_addr().unwrap());
    let out = flock(&[
        "fly",
        "quad_pf",
        "--vehicle",
        &vehicle,
        "--connect-timeout",
        "0.3",
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the flight stopped: agent 1: no vehicle heard on udpout:127.0.0.1:"),
        "{stderr}"
    );
    assert!(text(&out.stdout).contains("fault: agent 1: no vehicle heard"));
}
