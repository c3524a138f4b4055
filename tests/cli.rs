//! Integration tests of the `dipolar` binary: they run the real executable, as a user would.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn dipolar(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the dipolar binary runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn json_lines(o: &Output) -> Vec<serde_json::Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).expect("each output line is JSON"))
        .collect()
}

#[test]
fn optics_json_reproduces_reference_values() {
    let o = dipolar(
        &[
            "optics",
            "--sigma-a",
            "0.032,0.17,0.48",
            "--sigma-s-prime",
            "0.74,0.88,1.01",
            "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["eta"], 1.3);
    let ch = v["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 3);
    for (c, (ld, rd)) in [(3.6733, 0.435956), (1.3665, 0.227331), (0.6827, 0.130999)]
        .into_iter()
        .enumerate()
    {
        assert!((ch[c]["ld"].as_f64().unwrap() - ld).abs() < 5e-5);
        assert!((ch[c]["rd"].as_f64().unwrap() - rd).abs() < 5e-6);
        for key in ["sigma_a", "sigma_s_prime", "alpha_prime"] {
            assert!(ch[c][key].is_number(), "{key}");
        }
    }
    // And back from (rd, ld), any number of channels.
    let o = dipolar(
        &["optics", "--rd", "0.435956", "--ld", "3.6733", "--json"],
        "",
    );
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["channels"][0]["sigma_a"].as_f64().unwrap() - 0.032).abs() < 1e-5);
}

#[test]
fn optics_table_and_infinite_translucency() {
    let o = dipolar(&["optics", "--sigma-a", "0", "--sigma-s-prime", "1"], "");
    assert!(o.status.success());
    assert!(stdout(&o).contains("inf"), "{}", stdout(&o));
    let o = dipolar(
        &["optics", "--sigma-a", "0", "--sigma-s-prime", "1", "--json"],
        "",
    );
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(
        v["channels"][0]["ld"].is_null(),
        "JSON has no infinity: null"
    );
}

#[test]
fn optics_rejects_bad_input_with_a_message() {
    for (args, needle) in [
        (&["optics", "--rd", "1.5", "--ld", "1"][..], "rd = 1.5"),
        (
            &["optics", "--sigma-a", "0.1,0.2", "--sigma-s-prime", "1"][..],
            "channels",
        ),
        (
            &["optics", "--sigma-a", "-1", "--sigma-s-prime", "1"][..],
            "sigma_a",
        ),
        (
            &[
                "optics",
                "--sigma-a",
                "0.1",
                "--sigma-s-prime",
                "1",
                "--eta",
                "0.5",
            ][..],
            "eta",
        ),
    ] {
        let o = dipolar(args, "");
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // A malformed command line is clap's exit code 2, with a hint.
    let o = dipolar(&["optics", "--sigma-a", "x", "--sigma-s-prime", "1"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a number"));
}

#[test]
fn synthesised_profiles_fit_back() {
    let p = dipolar(
        &["profiles", "--preset", "female-lips", "--points", "3"],
        "",
    );
    assert!(p.status.success());
    let lines = stdout(&p);
    let fits = dipolar(&["fit-profiles"], &lines);
    assert!(
        fits.status.success(),
        "{}",
        String::from_utf8_lossy(&fits.stderr)
    );
    let inputs: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let outputs = json_lines(&fits);
    assert_eq!(outputs.len(), 9);
    for (i, o) in inputs.iter().zip(&outputs) {
        let truth = &i["truth"];
        for (key, tol) in [("ld", 0.01), ("sigma_a", 0.02), ("sigma_s_prime", 0.02)] {
            let (got, want) = (o[key].as_f64().unwrap(), truth[key].as_f64().unwrap());
            assert!((got - want).abs() < tol * want, "{key}: {got} vs {want}");
        }
        assert!(o["flags"].as_array().unwrap().is_empty(), "{o}");
    }
}

#[test]
fn fit_profiles_reports_bad_lines_and_goes_on() {
    let good = stdout(&dipolar(
        &["profiles", "--sigma-a", "0.1", "--sigma-s-prime", "1.2"],
        "",
    ));
    let zeros = format!(
        "{{\"rd\": 0.3, \"pitch_mm\": 0.3, \"profile\": [{}]}}",
        vec!["0"; 40].join(",")
    );
    let input = format!(
        "not json\n{good}{{\"rd\": 0.3}}\n{zeros}\n{{\"rd\":0.3,\"pitch_mm\":0.3,\"profile\":[1,2]}}\n"
    );
    let o = dipolar(&["fit-profiles"], &input);
    assert_eq!(o.status.code(), Some(3), "some lines failed");
    let out = json_lines(&o);
    assert_eq!(out.len(), 5);
    assert_eq!(out[0]["line"], 1);
    assert!(
        out[0]["error"]
            .as_str()
            .unwrap()
            .contains("not a profile line")
    );
    assert!(out[1]["ld"].is_number() && out[1]["line"] == 2);
    assert!(out[2]["error"].as_str().unwrap().contains("pitch_mm"));
    assert!(
        out[3]["ld"].is_null() && out[3]["flags"][0] == "low_signal",
        "{}",
        out[3]
    );
    assert!(out[4]["error"].as_str().unwrap().contains("2 readings"));
}

#[test]
fn help_teaches() {
    let o = dipolar(&["--help"], "");
    let text = stdout(&o);
    for needle in [
        "optics",
        "fit-profiles",
        "profiles",
        "Exit codes",
        "Examples",
    ] {
        assert!(text.contains(needle), "--help lacks {needle}");
    }
    let o = dipolar(&["fit-profiles", "--help"], "");
    assert!(stdout(&o).contains("Flags:") && stdout(&o).contains("\"column\""));
}
