//! One-request commands against a fake exod: what is sent, what is printed, exit codes.

mod common;

use common::{DESCRIBE, Fake, Handler, Publish, exoctl, exoctl_in, stderr, stdout, temp_dir};
use exo_ipc::{CommandKind, CommandReply};

/// The first page of the fake's parameter table.
const FIRST_PAGE: &str = "pid.elbow.kp = 0.01 V/deg [0, 10]\npid.elbow.ki = 0.2 V/";

/// Accepts `mode pid`, refuses other laws, answers parameters and lists; leaves `enable`
/// unanswered when `mute_enable`.
fn handler(mute_enable: bool) -> Handler {
    Box::new(move |request| {
        let text = request.text.as_str();
        Some(match request.kind {
            CommandKind::Describe => CommandReply::accepted(DESCRIBE),
            CommandKind::Mode if text == "pid" => CommandReply::accepted(""),
            CommandKind::Mode => {
                CommandReply::refused(&format!("unknown law '{text}' (laws: pid)"))
            }
            CommandKind::Enable if mute_enable => return None,
            CommandKind::Enable => CommandReply::accepted("enabled"),
            CommandKind::ListModes => CommandReply::accepted("pid"),
            // Two pages: each reply's value is the byte the next one starts at, -1 at the end.
            CommandKind::ListParams if request.value == 0.0 => CommandReply {
                value: FIRST_PAGE.len() as f64,
                ..CommandReply::accepted(FIRST_PAGE)
            },
            CommandKind::ListParams => CommandReply {
                value: -1.0,
                ..CommandReply::accepted("(deg s) [0, 100]")
            },
            CommandKind::ParamGet => CommandReply {
                value: 0.0125,
                ..CommandReply::accepted("")
            },
            CommandKind::Reset => CommandReply::refused("the stop cause is still present"),
            _ => CommandReply::accepted(""),
        })
    })
}

#[test]
fn a_refused_command_exits_1_with_the_reason_and_an_accepted_one_exits_0() {
    let fake = Fake::start(Publish::Silent, Some(handler(false)));
    let refused = exoctl(&["--rig", &fake.rig, "mode", "lqr"]);
    assert_eq!(refused.status.code(), Some(1));
    assert_eq!(stderr(&refused), "refused: unknown law 'lqr' (laws: pid)\n");
    assert!(refused.stdout.is_empty());

    let accepted = exoctl(&["--rig", &fake.rig, "mode", "pid"]);
    assert_eq!(accepted.status.code(), Some(0), "{}", stderr(&accepted));
    assert!(
        accepted.stdout.is_empty(),
        "empty reply text prints nothing"
    );

    let enabled = exoctl(&["--rig", &fake.rig, "enable"]);
    assert_eq!(enabled.status.code(), Some(0));
    assert_eq!(stdout(&enabled), "enabled\n");

    let reset = exoctl(&["--rig", &fake.rig, "reset"]);
    assert_eq!(reset.status.code(), Some(1));
    assert_eq!(stderr(&reset), "refused: the stop cause is still present\n");

    let seen = fake.seen();
    let kinds: Vec<CommandKind> = seen.iter().map(|s| s.kind).collect();
    assert_eq!(
        kinds,
        [
            CommandKind::Mode,
            CommandKind::Mode,
            CommandKind::Enable,
            CommandKind::Reset
        ]
    );
    assert_eq!(seen[0].text, "lqr");
    assert_eq!(seen[1].text, "pid");
}

#[test]
fn lists_and_parameters() {
    let fake = Fake::start(Publish::Silent, Some(handler(false)));
    let modes = exoctl(&["--rig", &fake.rig, "list-modes"]);
    assert_eq!(modes.status.code(), Some(0));
    assert_eq!(stdout(&modes), "pid\n");

    let list = exoctl(&["--rig", &fake.rig, "param", "list"]);
    assert_eq!(list.status.code(), Some(0));
    assert_eq!(
        stdout(&list),
        "pid.elbow.kp = 0.01 V/deg [0, 10]\npid.elbow.ki = 0.2 V/(deg s) [0, 100]\n"
    );

    let get = exoctl(&["--rig", &fake.rig, "param", "get", "pid.elbow.kp"]);
    assert_eq!(get.status.code(), Some(0));
    assert_eq!(stdout(&get), "0.0125\n");

    let set = exoctl(&["--rig", &fake.rig, "param", "set", "pid.elbow.ki", "-0.5"]);
    assert_eq!(set.status.code(), Some(0), "{}", stderr(&set));

    let seen = fake.seen();
    assert_eq!(seen[0].kind, CommandKind::ListModes);
    assert_eq!(
        [(seen[1].kind, seen[1].value), (seen[2].kind, seen[2].value)],
        [
            (CommandKind::ListParams, 0.0),
            (CommandKind::ListParams, FIRST_PAGE.len() as f64)
        ],
        "the list is asked for page by page: {seen:?}"
    );
    assert_eq!(
        (seen[3].kind, seen[3].text.as_str()),
        (CommandKind::ParamGet, "pid.elbow.kp")
    );
    assert_eq!(
        (seen[4].kind, seen[4].text.as_str(), seen[4].value),
        (CommandKind::ParamSet, "pid.elbow.ki", -0.5)
    );
}

#[test]
fn stop_traj_and_inject_send_what_exod_expects() {
    let fake = Fake::start(Publish::Silent, Some(handler(false)));
    let dir = temp_dir("traj");
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    std::fs::write(dir.join("runs/flexion.csv"), "t_s,elbow\n0,10\n1,20\n").unwrap();
    let canonical = dir.join("runs/flexion.csv").canonicalize().unwrap();

    let stop = exoctl(&["--rig", &fake.rig, "stop"]);
    assert_eq!(stop.status.code(), Some(0));
    let sine = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";
    let traj = exoctl(&["--rig", &fake.rig, "traj", sine]);
    assert_eq!(traj.status.code(), Some(0));
    let csv = exoctl_in(
        &[
            "--rig",
            &fake.rig,
            "traj",
            "csv:file=runs/../runs/flexion.csv",
        ],
        &dir,
    );
    assert_eq!(csv.status.code(), Some(0), "{}", stderr(&csv));
    let inject = exoctl(&[
        "--rig",
        &fake.rig,
        "inject",
        "--joint",
        "elbow",
        "--torque-nm",
        "-2.5",
        "--duration-ms",
        "200",
    ]);
    assert_eq!(inject.status.code(), Some(0), "{}", stderr(&inject));

    let seen = fake.seen();
    assert_eq!(seen[0].kind, CommandKind::Stop);
    assert_eq!(seen[0].stop_cause, "command", "an operator stop");
    assert_eq!(
        (seen[1].kind, seen[1].text.as_str()),
        (CommandKind::Trajectory, sine)
    );
    assert_eq!(seen[2].kind, CommandKind::Trajectory);
    assert_eq!(seen[2].text, format!("csv:file={}", canonical.display()));
    assert!(canonical.is_absolute());
    assert_eq!(
        (seen[3].kind, seen[3].text.as_str()),
        (
            CommandKind::Inject,
            "joint=elbow,torque_nm=-2.5,duration_ms=200,ramp_ms=0"
        )
    );

    let missing = exoctl_in(&["--rig", &fake.rig, "traj", "csv:file=nope.csv"], &dir);
    assert_eq!(missing.status.code(), Some(2));
    assert!(
        stderr(&missing).contains("nope.csv"),
        "{}",
        stderr(&missing)
    );
    assert_eq!(fake.seen().len(), 4, "nothing sent for a missing file");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_answer_is_an_ipc_failure() {
    let fake = Fake::start(Publish::Silent, Some(handler(true)));
    let started = std::time::Instant::now();
    let out = exoctl(&["--rig", &fake.rig, "enable"]);
    assert_eq!(out.status.code(), Some(4));
    assert_eq!(
        stderr(&out),
        format!(
            "exod did not answer the enable request on exo/{}/command within 2000 ms\n",
            fake.rig
        )
    );
    assert!(started.elapsed() >= std::time::Duration::from_secs(2));
}

#[test]
fn a_missing_command_service_is_not_running() {
    // State published, command service missing entirely: exod is not (fully) there.
    let fake = Fake::start(Publish::Silent, None);
    let out = exoctl(&["--rig", &fake.rig, "disable"]);
    assert_eq!(out.status.code(), Some(3));
    assert_eq!(
        stderr(&out),
        format!("exod is not running for rig '{}'\n", fake.rig)
    );
}

#[test]
fn text_too_long_is_a_usage_error_and_nothing_is_sent() {
    let fake = Fake::start(Publish::Silent, Some(handler(false)));
    let spec = format!("hold:joint={},q_deg=10", "e".repeat(1100));
    let out = exoctl(&["--rig", &fake.rig, "traj", &spec]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        stderr(&out),
        format!(
            "trajectory spec is too long for one command ({} bytes; at most 1024)\n",
            spec.len()
        )
    );
    assert!(fake.seen().is_empty());
}
