//! What exoctl answers without a rig: completions, help, argument errors.

mod common;

use common::{exoctl, stderr, stdout};

#[test]
fn completions_for_each_shell_name_exoctl() {
    let bash = exoctl(&["completions", "bash"]);
    assert_eq!(bash.status.code(), Some(0));
    let script = stdout(&bash);
    assert!(script.contains("_exoctl()"), "{script}");
    assert!(
        script.contains("complete -F _exoctl"),
        "registers for exoctl"
    );
    assert!(script.contains("list-modes") && script.contains("record"));

    // `exoctl mode fu<Tab>` completes the law's name, in every shell.
    let mode_line = script
        .lines()
        .skip_while(|line| !line.contains("exoctl__subcmd__mode)"))
        .find(|line| line.contains("opts="))
        .unwrap_or_default();
    assert!(
        mode_line.contains("fuzzy-zero-force") && mode_line.contains("weight-support-ffcm"),
        "{mode_line:?}"
    );

    let zsh = exoctl(&["completions", "zsh"]);
    assert!(stdout(&zsh).starts_with("#compdef exoctl"));
    assert!(stdout(&zsh).contains("fuzzy-zero-force"));
    let fish = exoctl(&["completions", "fish"]);
    assert!(stdout(&fish).contains("complete -c exoctl"));
    assert!(stdout(&fish).contains("fuzzy-zero-force"));

    let bad = exoctl(&["completions", "tcsh"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn help_documents_the_exit_codes() {
    let help = exoctl(&["--help"]);
    assert_eq!(help.status.code(), Some(0));
    let text = stdout(&help);
    for line in [
        "Exit codes:",
        "0  ok",
        "1  refused by exod",
        "2  usage or configuration error",
        "3  exod is not running for the rig",
        "4  IPC failure",
    ] {
        assert!(text.contains(line), "missing '{line}' in:\n{text}");
    }
}

#[test]
fn bad_arguments_are_usage_errors() {
    let nan = exoctl(&["--rig", "x", "param", "set", "pid.elbow.kp", "NaN"]);
    assert_eq!(nan.status.code(), Some(2));
    assert!(stderr(&nan).contains("finite number"));
    let duration = exoctl(&["--rig", "x", "record", "--out", "a.csv", "--for", "10"]);
    assert_eq!(duration.status.code(), Some(2));
    let hz = exoctl(&["--rig", "x", "watch", "--hz", "0"]);
    assert_eq!(hz.status.code(), Some(2));
}
