//! The three-process system: `exod` and `exo-supervisor` on the virtual rig as child
//! processes, driven only through `exoctl`.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use exo_tests::{TempDir, binary, rig_file, unique_rig_name};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde_json::Value;

/// Heartbeat timeout of the test rigs, ms (the shipped file says 50; see `System::start`).
const HEARTBEAT_TIMEOUT_MS: f64 = 200.0;

/// exod and (optionally) the supervisor of one uniquely named virtual rig.
struct System {
    name: String,
    /// The shipped rig file, under `config/rigs`.
    file: &'static str,
    overrides: Vec<String>,
    exod: Child,
    supervisor: Option<Child>,
    /// Holds exod's log (its stderr), `exod.log`.
    log_dir: TempDir,
}

impl System {
    /// Starts exod on the virtual elbow (disabled, no trajectory) and waits until `exoctl
    /// status` answers.
    fn start(tag: &str, overrides: &[&str]) -> System {
        System::start_on("virtual-elbow.toml", tag, overrides)
    }

    /// [`System::start`] on the shipped rig file `file`.
    fn start_on(file: &'static str, tag: &str, overrides: &[&str]) -> System {
        let name = unique_rig_name(tag);
        // Parallel tests share two cores, and a process can be starved for tens of ms: the
        // timing watchdogs get room so that they only fire where a test means them to.
        let mut all = vec![
            format!("name={name}"),
            "overrun.max_consecutive=10000".into(),
            "supervisor.stale_after_ms=2000".into(),
            format!("supervisor.heartbeat_timeout_ms={HEARTBEAT_TIMEOUT_MS}"),
        ];
        all.extend(overrides.iter().map(|o| o.to_string()));
        let mut exod = Command::new(binary("exod"));
        exod.arg("--rig").arg(rig_file(file)).arg("--quiet");
        for o in &all {
            exod.args(["--set", o]);
        }
        let log_dir = TempDir::new(&name);
        let log = std::fs::File::create(log_dir.path().join("exod.log")).expect("exod.log");
        let exod = exod.stderr(log).spawn().expect("exod starts");
        let system = System {
            name,
            file,
            overrides: all,
            exod,
            supervisor: None,
            log_dir,
        };
        system.wait_for(Duration::from_secs(20), "exod answers", |s| {
            s.exoctl(&["status", "--json"]).status.success()
        });
        system
    }

    /// Starts the supervisor with the rig's overrides plus `extra` (its own limits).
    fn start_supervisor(&mut self, extra: &[&str]) {
        let mut supervisor = Command::new(binary("exo-supervisor"));
        supervisor.arg("--rig").arg(rig_file(self.file));
        for o in self
            .overrides
            .iter()
            .map(String::as_str)
            .chain(extra.iter().copied())
        {
            supervisor.args(["--set", o]);
        }
        self.supervisor = Some(
            supervisor
                .stderr(Stdio::null())
                .spawn()
                .expect("supervisor starts"),
        );
        self.wait_for(Duration::from_secs(20), "supervisor heartbeat", |s| {
            s.status()["supervisor"]["heartbeat_age_ms"]
                .as_f64()
                .is_some_and(|age| age < 100.0)
        });
    }

    fn exoctl(&self, args: &[&str]) -> Output {
        Command::new(binary("exoctl"))
            .args(["--rig", &self.name])
            .args(args)
            .output()
            .expect("exoctl runs")
    }

    /// `exoctl ARGS` must succeed.
    fn ok(&self, args: &[&str]) -> String {
        let out = self.exoctl(args);
        assert!(
            out.status.success(),
            "exoctl {args:?} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// `exoctl ARGS` must be refused (exit 1) with `reason` in its message.
    fn refused(&self, args: &[&str], reason: &str) {
        let out = self.exoctl(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "exoctl {args:?}: {stderr}");
        assert!(
            stderr.contains(reason),
            "exoctl {args:?}: {stderr:?} lacks {reason:?}"
        );
    }

    /// What exod has logged so far.
    fn exod_log(&self) -> String {
        std::fs::read_to_string(self.log_dir.path().join("exod.log")).unwrap_or_default()
    }

    /// Pushes `joint` like a person would (`exoctl inject`: `torque_nm`, built up over
    /// `ramp_ms`, for `duration_ms`) until the rig stops; the stop status.
    fn push_until_stopped(
        &self,
        joint: &str,
        torque_nm: &str,
        duration_ms: &str,
        ramp_ms: &str,
    ) -> Value {
        self.ok(&[
            "inject",
            "--joint",
            joint,
            "--torque-nm",
            torque_nm,
            "--duration-ms",
            duration_ms,
            "--ramp-ms",
            ramp_ms,
        ]);
        self.wait_for(Duration::from_secs(10), "a stop", |s| {
            s.status()["state"] != "enabled"
        });
        self.status()
    }

    fn status(&self) -> Value {
        serde_json::from_str(&self.ok(&["status", "--json"])).expect("status --json is JSON")
    }

    fn wait_for(&self, timeout: Duration, what: &str, mut done: impl FnMut(&System) -> bool) {
        let started = Instant::now();
        while !done(self) {
            assert!(started.elapsed() < timeout, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for System {
    fn drop(&mut self) {
        for child in self
            .supervisor
            .iter_mut()
            .chain(std::iter::once(&mut self.exod))
        {
            let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
            let _ = child.wait();
        }
    }
}

/// Rows of an `exoctl record` CSV, as maps from column name to text.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("recording exists");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn assert_contiguous(header: &[String], rows: &[Vec<String>]) {
    let seq = column(header, "sequence");
    for pair in rows.windows(2) {
        let a: u64 = pair[0][seq].parse().unwrap();
        let b: u64 = pair[1][seq].parse().unwrap();
        assert_eq!(b, a + 1, "gap in the recording");
    }
}

#[test]
fn exoctl_drives_the_rig_and_every_refusal_says_why() {
    let mut rig = System::start("drive", &["supervisor.required=true"]);
    rig.start_supervisor(&[]);
    let status = rig.status();
    assert_eq!(status["state"], "disabled");
    assert_eq!(status["supervisor"]["required"], true);
    assert_eq!(status["mode"], "pid");

    rig.refused(
        &["mode", "nonsense"],
        "unknown mode 'nonsense' (this rig runs: pid, ann-ukf, ann-ukf-noxi; exoctl list-modes \
         shows all)",
    );
    // Every law, the active one and those the valve elbow (no [model], no pair) cannot run
    // marked.
    let modes = rig.ok(&["list-modes"]);
    let modes: Vec<(&str, &str)> = modes
        .lines()
        .map(|line| {
            line.split_once(' ')
                .map_or((line, ""), |(n, m)| (n, m.trim()))
        })
        .collect();
    let unavailable = "not on this rig";
    assert_eq!(
        modes,
        [
            ("pid", "active"),
            ("ann-ukf", ""),
            ("ann-ukf-noxi", ""),
            ("pd", unavailable),
            ("pd-gravity", unavailable),
            ("pd-robust", unavailable),
            ("pd-adaptive-gravity", unavailable),
            ("zero-force-pid", unavailable),
            ("fuzzy-zero-force", unavailable),
            ("transparent", unavailable),
            ("weight-support-bc", unavailable),
            ("weight-support-fftf", unavailable),
            ("weight-support-ffcm", unavailable),
            ("impedance-aan", unavailable),
        ]
    );
    rig.refused(
        &["mode", "ukf"],
        "unknown mode 'ukf' (did you mean one of ann-ukf, ann-ukf-noxi? this rig runs: pid,",
    );
    rig.refused(
        &["mode", "fuzy-zero-force"],
        "unknown mode 'fuzy-zero-force' (did you mean fuzzy-zero-force? this rig runs: pid,",
    );
    assert_eq!(
        rig.ok(&["mode", "ann-ukf"]),
        "mode ann-ukf (was pid); the rig is disabled: exoctl enable lets it drive\n"
    );
    // At once, whether or not a sample has shown the switch yet: the new law is the active
    // one, and a bare parameter name is its.
    assert!(
        rig.ok(&["list-modes"])
            .contains("ann-ukf               active")
    );
    rig.ok(&["param", "get", "eta"]);
    assert_eq!(rig.status()["mode"], "ann-ukf");
    assert_eq!(
        rig.ok(&["mode", "ann-ukf"]),
        "mode ann-ukf (already active); the rig is disabled: exoctl enable lets it drive\n"
    );
    rig.ok(&["mode", "pid"]);
    assert_eq!(rig.status()["mode"], "pid");
    // The virtual elbow declares no [model]: the model-based laws are refused, and the rig
    // keeps its law.
    rig.refused(&["mode", "pd-gravity"], "needs the rig's declared model");
    rig.refused(
        &["mode", "fuzzy-zero-force"],
        "needs the rig's declared model",
    );
    assert_eq!(rig.status()["mode"], "pid");
    rig.refused(
        &[
            "traj",
            "sine:joint=elbow,amp_deg=50,offset_deg=50,freq_hz=0.05",
        ],
        "outside the limits -5.00..85.00 deg of joint 'elbow'",
    );
    rig.refused(
        &[
            "traj",
            "sine:joint=knee,amp_deg=5,offset_deg=10,freq_hz=0.05",
        ],
        "no joint 'knee'",
    );
    assert_eq!(
        rig.ok(&[
            "traj",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
        ]),
        "following sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05; the rig is \
         disabled: exoctl enable leads it in from where the joint is\n"
    );
    assert_eq!(
        rig.ok(&["enable"]),
        "enabled: each joint holds where it is, or leads in to its trajectory from there\n"
    );
    assert_eq!(rig.ok(&["enable"]), "enabled (already)\n");
    let enabled = rig.status();
    assert_eq!(enabled["state"], "enabled");
    assert_eq!(enabled["mode"], "pid");
    rig.wait_for(Duration::from_secs(10), "the elbow lifts", |s| {
        s.status()["joints"][0]["q_deg"].as_f64().unwrap() > 15.0
    });
    let moving = rig.status();
    assert!(moving["joints"][0]["ref_deg"].as_f64().unwrap() > 17.5);
    assert!(moving["joints"][0]["pressure_mpa"].as_f64().unwrap() > 0.02);

    rig.refused(
        &["param", "set", "pid.elbow.kp", "-1"],
        "pid.elbow.kp: must be >= 0 Pa/rad (got -1)",
    );
    // A wrong name says which part is wrong and what that part may be.
    rig.refused(
        &["param", "get", "pid.knee.kp"],
        "unknown parameter 'pid.knee.kp': no joint 'knee' (joints: elbow)",
    );
    rig.refused(
        &["param", "get", "pid.elbow.kq"],
        "unknown parameter 'pid.elbow.kq': pid has no 'kq' (it has: kp, ki, kd,",
    );
    rig.refused(
        &["param", "get", "pdi.elbow.kp"],
        "unknown parameter 'pdi.elbow.kp': no law 'pdi' (laws: pid, ann-ukf,",
    );
    assert!(
        rig.ok(&["param", "get", "pid.elbow.kp"])
            .contains("34377.5")
    );
    rig.ok(&["param", "set", "pid.elbow.kp", "40000"]);
    assert!(rig.ok(&["param", "get", "pid.elbow.kp"]).contains("40000"));
    // A bare name is the active law's parameter on every joint.
    assert!(
        rig.ok(&["param", "set", "kp", "38000"])
            .contains("pid.elbow.kp = 38000")
    );
    assert!(rig.ok(&["param", "get", "kp"]).contains("38000"));
    rig.refused(
        &["param", "set", "alpha", "0.5"],
        "alpha: the active law pid has no such parameter (it has: kp, ki, kd",
    );

    rig.ok(&["stop"]);
    let stopped = rig.status();
    assert!(["stopping", "stopped"].contains(&stopped["state"].as_str().unwrap()));
    assert_eq!(stopped["stop_cause"], "command");
    rig.refused(
        &["enable"],
        "a stop is latched (command, detected by exod); reset it first",
    );
    rig.ok(&["reset"]);
    assert_eq!(rig.status()["state"], "disabled");
    // The vented arm falls back; enabling while it is faster than its velocity limit, or
    // while it swings past its -5 deg limit, is refused with the reason, and works once it
    // has settled (slow and inside the limits: a swing's turning point is slow too).
    rig.wait_for(Duration::from_secs(10), "the arm settles", |s| {
        let joint = &s.status()["joints"][0];
        joint["dq_deg_s"].as_f64().unwrap().abs() < 5.0 && joint["q_deg"].as_f64().unwrap() > -4.5
    });
    rig.ok(&["enable"]);
    assert_eq!(rig.status()["state"], "enabled");
}

/// The 5-DOF arm's parameter table (seven laws on five joints) is several times what one
/// reply holds: `param list` gets it page by page, every line whole and none twice; and the
/// ANN laws, which command valves, are refused there with the reason.
#[test]
fn a_long_parameter_table_is_listed_whole() {
    let rig = System::start_on("upper-limb-5dof-torque.toml", "params", &[]);
    let list = rig.ok(&["param", "list"]);
    // A reply holds 1024 bytes of text.
    assert!(list.len() > 4 * 1024, "{} bytes", list.len());
    let mut names: Vec<&str> = list
        .lines()
        .map(|line| {
            let (name, rest) = line.split_once(" = ").expect("name = value");
            assert!(rest.ends_with(')'), "{line:?} is cut");
            name
        })
        .collect();
    let count = names.len();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), count, "a line listed twice");
    // pid and fuzzy-zero-force: 5 and 3 parameters on each of the 5 joints.
    assert_eq!(names.iter().filter(|n| n.starts_with("pid.")).count(), 25);
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("fuzzy-zero-force."))
            .count(),
        15
    );
    assert!(names.contains(&"fuzzy-zero-force.wrist.kd_s"));
    rig.refused(
        &["mode", "ann-ukf"],
        "law 'ann-ukf' commands the valve of one muscle per joint in volts, and joint \
         'shoulder1'",
    );
    assert_eq!(rig.status()["mode"], "pid");
    // The command users type most: it says the arm now follows the person, and the state
    // shows the fuzzy schedule's gain at work (001: kp 5 scaled by at most 1 + 1).
    rig.ok(&["enable"]);
    assert_eq!(
        rig.ok(&["mode", "fuzzy-zero-force"]),
        "mode fuzzy-zero-force (was pid); driving the rig: it follows the person, not the \
         trajectory\n"
    );
    rig.wait_for(Duration::from_secs(5), "the schedule's kp", |s| {
        let kp = s.status()["joints"][0]["outer_loop_kp"].as_f64().unwrap();
        kp > 0.0 && kp <= 10.0
    });
    rig.refused(
        &["traj", "hold:joint=shoulder1,q_deg=10"],
        "the active law fuzzy-zero-force follows the person, not a trajectory; switch to a law \
         that tracks",
    );
    assert_eq!(
        rig.ok(&["mode", "pid"]),
        "mode pid (was fuzzy-zero-force); driving the rig: it holds the arm where it is \
         (exoctl traj moves it)\n"
    );
    // From where the arm was held to 10 deg, at up to 20 deg/s.
    let reply = rig.ok(&["traj", "hold:joint=shoulder1,q_deg=10"]);
    assert!(
        reply.starts_with("following hold:joint=shoulder1,q_deg=10; it leads in from "),
        "{reply}"
    );
    assert!(reply.contains(" s\n"), "{reply}");
}

/// The ABLE elbow's relaxed forearm, limp, comes to rest on its end stop below the joint's
/// limit: enable is refused with the limit, and on the simulator with how to push it back.
/// A push brings it inside, and enable then works.
#[test]
fn a_joint_resting_past_its_limit_is_refused_with_a_way_out() {
    let rig = System::start_on("able-elbow.toml", "endstop", &[]);
    rig.wait_for(Duration::from_secs(10), "the forearm rests", |s| {
        let joint = &s.status()["joints"][0];
        // On the stop (10 deg past the limit), not at the apex of a bounce on the way.
        joint["q_deg"].as_f64().unwrap() < -95.5 && joint["dq_deg_s"].as_f64().unwrap().abs() < 1.0
    });
    rig.refused(
        &["enable"],
        "joint_limit on elbow at -95.94 deg, limits -85.94..39.53 deg, detected by exod); on \
         the simulator, `exoctl inject --joint elbow --torque-nm T --duration-ms D` pushes it \
         back inside",
    );
    rig.ok(&[
        "inject",
        "--joint",
        "elbow",
        "--torque-nm",
        "3",
        "--duration-ms",
        "5000",
        "--ramp-ms",
        "500",
    ]);
    rig.wait_for(Duration::from_secs(10), "enable once inside", |s| {
        s.exoctl(&["enable"]).status.success()
    });
    assert_eq!(rig.status()["state"], "enabled");
}

#[test]
fn record_has_every_sample_while_another_client_watches() {
    let rig = System::start("record", &[]);
    rig.ok(&[
        "traj",
        "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
    ]);
    rig.ok(&["enable"]);
    let mut watch = Command::new(binary("exoctl"))
        .args(["--rig", &rig.name, "watch"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let dir = TempDir::new("record");
    let out = dir.path().join("rec.csv");
    rig.ok(&["record", "--out", out.to_str().unwrap(), "--for", "10s"]);
    assert!(watch.try_wait().unwrap().is_none(), "watch still runs");
    let _ = kill(Pid::from_raw(watch.id() as i32), Signal::SIGINT);
    let _ = watch.wait();

    let (header, rows) = read_csv(&out);
    assert!(rows.len().abs_diff(10_000) <= 2, "{} rows", rows.len());
    assert_contiguous(&header, &rows);
    for name in [
        "sequence",
        "t_s",
        "elbow.q_deg",
        "elbow.ref_deg",
        "elbow.pressure_mpa",
    ] {
        column(&header, name);
    }
}

#[test]
fn killing_a_recorder_leaves_the_daemon_and_the_other_clients_alone() {
    let rig = System::start("killrec", &[]);
    rig.ok(&[
        "traj",
        "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
    ]);
    rig.ok(&["enable"]);
    let dir = TempDir::new("killrec");
    let kept = dir.path().join("kept.csv");
    let mut keeper = Command::new(binary("exoctl"))
        .args([
            "--rig",
            &rig.name,
            "record",
            "--out",
            kept.to_str().unwrap(),
            "--for",
            "4s",
        ])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut victim = Command::new(binary("exoctl"))
        .args(["--rig", &rig.name, "record", "--out"])
        .arg(dir.path().join("victim.csv"))
        .args(["--for", "60s"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    victim.kill().unwrap(); // SIGKILL
    victim.wait().unwrap();

    assert!(
        keeper.wait().unwrap().success(),
        "the other recorder finished"
    );
    let (header, rows) = read_csv(&kept);
    assert!(rows.len().abs_diff(4_000) <= 2, "{} rows", rows.len());
    assert_contiguous(&header, &rows);
    let before = rig.status()["sequence"].as_u64().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let after = rig.status();
    assert!(
        after["sequence"].as_u64().unwrap() > before + 100,
        "exod keeps running"
    );
    assert_eq!(after["state"], "enabled", "{after}");
}

#[test]
fn a_dead_supervisor_stops_the_rig_within_its_timeout_and_enable_waits_for_reset() {
    let mut rig = System::start("supkill", &["supervisor.required=true"]);
    rig.refused(
        &["enable"],
        "the supervisor is required and has not been heard from",
    );
    rig.start_supervisor(&[]);
    rig.ok(&[
        "traj",
        "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
    ]);
    rig.ok(&["enable"]);
    let dir = TempDir::new("supkill");
    let out = dir.path().join("rec.csv");
    let mut recorder = Command::new(binary("exoctl"))
        .args([
            "--rig",
            &rig.name,
            "record",
            "--out",
            out.to_str().unwrap(),
            "--for",
            "3s",
        ])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let mut supervisor = rig.supervisor.take().unwrap();
    supervisor.kill().unwrap(); // SIGKILL
    supervisor.wait().unwrap();
    assert!(recorder.wait().unwrap().success());

    // From the recorded state: the first cycle out of `enabled` is a supervisor_timeout stop,
    // at most timeout + 5 cycles after the last heartbeat exod saw. These VMs pause for
    // milliseconds: a stall of the loop (a gap in t_s) is added to the allowance, and after a
    // stall longer than half the timeout exod deliberately gives the supervisor a full timeout
    // again (it could not have heard it while stalled), so the time counts from there.
    let (header, rows) = read_csv(&out);
    let state = column(&header, "state");
    let cause = column(&header, "stop_cause");
    let age = column(&header, "supervisor_heartbeat_age_ms");
    let t = column(&header, "t_s");
    let stop = rows
        .iter()
        .position(|r| r[state] != "enabled")
        .expect("the rig stopped during the recording");
    assert_eq!(rows[stop][cause], "supervisor_timeout");
    let ms = |row: usize, col: usize| {
        rows[row][col].parse::<f64>().unwrap() * if col == t { 1e3 } else { 1.0 }
    };
    let heard_at = ms(stop, t) - ms(stop, age);
    let first_silent = (1..=stop)
        .find(|&row| ms(row, t) > heard_at)
        .expect("rows after the last heartbeat");
    let mut counted_from = heard_at;
    let mut stalls = 0.0;
    for row in first_silent..=stop {
        let gap = ms(row, t) - ms(row - 1, t) - 1.0;
        if gap > HEARTBEAT_TIMEOUT_MS / 2.0 {
            counted_from = ms(row, t);
            stalls = 0.0;
        } else if gap > 0.0 {
            stalls += gap;
        }
    }
    let silent_for = ms(stop, t) - counted_from;
    assert!(
        silent_for > HEARTBEAT_TIMEOUT_MS - 1.0
            && silent_for <= HEARTBEAT_TIMEOUT_MS + 5.0 + stalls,
        "stopped {silent_for} ms into the supervisor's silence (stalls {stalls} ms)"
    );

    rig.refused(&["enable"], "a stop is latched (supervisor_timeout");
    rig.refused(&["reset"], "the cause is still present (supervisor_timeout");
    rig.start_supervisor(&[]);
    rig.refused(&["enable"], "a stop is latched");
    rig.ok(&["reset"]);
    rig.ok(&["enable"]);
    assert_eq!(rig.status()["state"], "enabled");
}

/// Pushes the elbow like a person would, building up to 20 N m over 3 s (past its 85 deg
/// limit, slower than its 120 deg/s velocity limit), and returns the stop status.
fn push_past_the_limit(rig: &System) -> Value {
    rig.ok(&["traj", "hold:joint=elbow,q_deg=20"]);
    rig.ok(&["enable"]);
    rig.wait_for(Duration::from_secs(10), "the elbow holds 20 deg", |s| {
        (s.status()["joints"][0]["q_deg"].as_f64().unwrap() - 20.0).abs() < 2.0
    });
    rig.push_until_stopped("elbow", "20", "5000", "3000")
}

/// The push takes the elbow 65 deg from its hold, past the 30 deg following limit: the limit
/// tests raise it so that the push reaches the joint limits.
const FOLLOW_ANY: &str = "joints[elbow].limits.max_following_error_deg=90";

#[test]
fn an_arm_pushed_off_its_hold_stops_on_the_following_limit() {
    let mut rig = System::start("following", &[]);
    rig.start_supervisor(&[]);
    let status = push_past_the_limit(&rig);
    assert_eq!(status["stop_cause"], "following_error", "{status}");
    assert_eq!(status["stop_detected_by"], "exod");
    assert_eq!(status["stop_joint"], "elbow");
}

#[test]
fn the_in_loop_interlock_catches_a_limit_violation() {
    let mut rig = System::start("interlock", &[FOLLOW_ANY]);
    rig.start_supervisor(&[]);
    let status = push_past_the_limit(&rig);
    assert_eq!(status["stop_cause"], "joint_limit", "{status}");
    assert_eq!(status["stop_detected_by"], "exod");
    assert_eq!(status["stop_joint"], "elbow");
}

#[test]
fn a_tighter_supervisor_limit_catches_it_first_and_the_cause_says_so() {
    let mut rig = System::start("tighter", &[FOLLOW_ANY]);
    rig.start_supervisor(&["supervisor.joints[0].max_deg=60"]);
    let status = push_past_the_limit(&rig);
    assert_eq!(status["stop_cause"], "supervisor", "{status}");
    assert_eq!(status["supervisor_check"], "joint_limit");
    assert_eq!(status["stop_detected_by"], "exo-supervisor");
    assert_eq!(status["stop_joint"], "elbow");
    // The cause is the supervisor's: it saw 60 deg crossed before the interlock saw its
    // 85 deg. (Where the arm is by the time this status is read is not asserted: the
    // injection keeps pushing the vented arm, and a loaded machine polls late.)
}

#[test]
fn a_frozen_encoder_under_fuzzy_zero_force_stops_the_rig_and_status_names_it() {
    // The 5-DOF arm: shoulder1's encoder freezes 1 s after exod starts. Under
    // fuzzy-zero-force no reference can fall behind; the drive's own position still moves
    // when the arm is pushed, and the two part by more than 2 deg.
    let rig = System::start_on(
        "upper-limb-5dof-torque.toml",
        "frozen",
        &["sim.joints[shoulder1].sensors.angle_freezes_at_s=1"],
    );
    rig.ok(&["mode", "fuzzy-zero-force"]);
    rig.ok(&["enable"]);
    assert_eq!(rig.status()["state"], "enabled");
    // Past the freeze (the simulator runs in real time with exod), the arm still at rest.
    std::thread::sleep(Duration::from_millis(1200));
    assert_eq!(
        rig.status()["state"],
        "enabled",
        "a frozen encoder at rest is no fault"
    );
    let status = rig.push_until_stopped("shoulder1", "4", "3000", "500");
    assert_eq!(status["stop_cause"], "sensor_invalid", "{status}");
    assert_eq!(status["stop_sensor"], "encoder_vs_drive", "{status}");
    assert_eq!(status["stop_joint"], "shoulder1");
    let text = rig.ok(&["status"]);
    assert!(
        text.contains(
            "sensor_invalid (detected by exod, joint shoulder1, sensor encoder_vs_drive): the \
             joint encoder and the drive's own position moved apart"
        ),
        "{text}"
    );
    // exod's journal has the stop as it happened, with the sensor.
    let log = rig.exod_log();
    assert!(
        log.contains("protective stop: sensor_invalid on shoulder1")
            && log.contains("sensor encoder_vs_drive"),
        "{log}"
    );
    // They stay apart: a reset is refused, and says why and what to do.
    rig.refused(
        &["reset"],
        "the cause is still present (sensor_invalid on shoulder1",
    );
    rig.refused(&["reset"], "sensor encoder_vs_drive");
    rig.refused(&["reset"], "then restart exod");
    assert_eq!(rig.status()["state"], "stopped");
}
