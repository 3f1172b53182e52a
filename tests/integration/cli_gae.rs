//! `pgae gae` end to end: the binary, its CSV in and out, and its errors.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn pgae(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pgae"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn pgae");
    // pgae stops reading at the first bad line, so the rest of the input may meet a closed
    // pipe: that is expected, not an error of the test.
    let written = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    if let Err(e) = written {
        assert_eq!(
            e.kind(),
            std::io::ErrorKind::BrokenPipe,
            "writing pgae's stdin: {e}"
        );
    }
    child.wait_with_output().unwrap()
}

// The hand-worked sequence of tests/gae_reference.rs, as CSV with both boolean spellings.
const HAND: &str = "reward,value,next_value,terminated,truncated
1,0,1,0,0
0,1,0,false,false
2,0,2,0,true
1,2,0,0,0
0,0,1,0,0
4,1,0,1,0
";

#[test]
fn table_of_hand_worked_case() {
    let out = pgae(
        &[
            "gae",
            "--gamma",
            "0.5",
            "--gae-lambda",
            "0.5",
            "-T",
            "2",
            "--partial",
            "1",
            "--bootstrap",
            "zero",
            "-",
        ],
        HAND,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let want = "t,window_start,used,truncated_advantage,full_advantage,bias,return
0,0,1,1.25,1.4375,0.1875,1.25
1,1,1,-0.25,-0.25,0,0.75
2,1,1,3,3,0,3
3,3,1,-1,-0.6875,0.3125,1
4,4,1,1.25,1.25,0,1.25
5,4,1,3,3,0,4
";
    assert_eq!(text, want);
}

#[test]
fn unused_and_undefined_cells_are_empty() {
    // T = ε = 4: steps 4 and 5 are in no window.
    let out = pgae(
        &["gae", "--gamma", "0.5", "--lambda", "0.5", "-T", "4"],
        HAND,
    );
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[5], "4,,0,,1.25,,");
    // A trailing unfinished episode has no full GAE.
    let out = pgae(
        &["gae", "-T", "1"],
        "reward,value,next_value,terminated,truncated\n1,0,0,0,0\n",
    );
    assert_eq!(
        String::from_utf8(out.stdout).unwrap().lines().nth(1),
        Some("0,0,1,1,,,1")
    );
}

#[test]
fn shipped_example_runs() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/rollout.csv");
    let out = pgae(&["gae", "--horizon", "16", "--partial", "8", path], "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1 + 48);
    // The first window has no episode end: only its first 8 steps are used; the next starts at 8.
    assert!(text.lines().nth(9).unwrap().starts_with("8,8,1,"));
}

fn assert_input_error(args: &[&str], stdin: &str, needle: &str) {
    let out = pgae(args, stdin);
    assert_eq!(
        out.status.code(),
        Some(2),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
}

#[test]
fn bad_input_exits_2_with_line_numbers() {
    assert_input_error(
        &["gae"],
        "reward,value,next_value,terminated\n1,0,0,0\n",
        "line 1: missing column `truncated`",
    );
    assert_input_error(
        &["gae"],
        "reward,value,next_value,terminated,truncated\n1,0,0,0,0\n1,abc,0,0,0\n",
        "line 3: column `value`: `abc` is not a number",
    );
    assert_input_error(
        &["gae"],
        "reward,value,next_value,terminated,truncated\nNaN,0,0,0,0\n",
        "line 2: column `reward`: `NaN` is not finite",
    );
    assert_input_error(
        &["gae"],
        "reward,value,next_value,terminated,truncated\n1,0,0,yes,0\n",
        "line 2: column `terminated`: `yes` is not a boolean",
    );
    assert_input_error(
        &["gae", "-T", "4", "--partial", "5"],
        HAND,
        "partial = 5 with T = 4",
    );
    assert_input_error(&["gae", "--gamma", "1.5"], HAND, "gamma must be in [0, 1]");
    assert_input_error(
        &["gae", "/nonexistent/file.csv"],
        "",
        "cannot open /nonexistent/file.csv",
    );
}
