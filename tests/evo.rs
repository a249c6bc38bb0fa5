//! evo (the trajectory evaluation tool, from PyPI) against `posefix eval`: `evo_ape` on the TUM
//! files of `posefix export` gives the APE eval prints, within 1e-6 m, for the corrected poses
//! and the odometry alone, for both methods; and evo reads the output MCAP itself (its
//! rosbags-based `bag2` reader, `/posefix/pose` and `/posefix/odometry` against
//! `/ground_truth`) to the same figures.
//!
//! Comparable options: evo's defaults, which are eval's: no alignment (`evo_ape` aligns only
//! with `-a`/`-s`; both trajectories are in the map frame), the translation part
//! (`--pose_relation trans_part`), stamps associated within 0.01 s (`--t_max_diff`, eval's
//! `--max-dt`). `.ci/run` installs evo and sets POSEFIX_REQUIRE_EVO=1; elsewhere the test
//! skips when `evo_ape` is missing.

mod support;

use std::path::Path;
use std::process::Command;
use support::{posefix_ok, s, scratch, stdout};

fn evo_available() -> bool {
    support::tool_available(
        "evo_ape",
        &["--help"],
        "POSEFIX_REQUIRE_EVO",
        "pip install evo",
    )
}

/// `evo_ape ARGS --save_results`: the statistics evo computed, as it stored them.
fn evo_ape(dir: &Path, name: &str, args: &[&str]) -> serde_json::Value {
    let zip = dir.join(format!("{name}.zip"));
    let _ = std::fs::remove_file(&zip);
    let o = Command::new("evo_ape")
        .args(args)
        .args(["--save_results", s(&zip), "--no_warnings"])
        // evo keeps its settings in ~/.evo: a fresh one per test
        .env("HOME", dir)
        .env("MPLBACKEND", "Agg")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "evo_ape {args:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    support::python_json(&[
        "-c",
        "import sys, zipfile; sys.stdout.write(zipfile.ZipFile(sys.argv[1]).read('stats.json').decode())",
        s(&zip),
    ])
}

fn assert_same_ape(what: &str, evo: &serde_json::Value, eval: &serde_json::Value) {
    for key in ["rmse", "mean", "median", "std", "min", "max"] {
        let (a, b) = (evo[key].as_f64().unwrap(), eval[key].as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-6,
            "{what}: evo's {key} {a} m, posefix eval's {b} m"
        );
    }
}

#[test]
fn evo_ape_gives_the_ape_posefix_eval_prints() {
    if !evo_available() {
        return;
    }
    let dir = scratch("evo", "ape");
    let input = dir.join("sim.mcap");
    // odometry and scans at other stamps, truth at the scans' stamps, a kidnap: a lost
    // stretch and a relocalization for the robust method
    posefix_ok(&[
        "simulate",
        "--scans",
        "400",
        "--seed",
        "11",
        "--kidnap-at",
        "200",
        "-o",
        s(&input),
    ]);
    for method in ["lecture", "robust"] {
        let out = dir.join(format!("{method}.mcap"));
        support::posefix_exits(
            &["run", s(&input), "-o", s(&out), "--method", method, "-q"],
            &[0, 3],
        );
        let eval: serde_json::Value =
            serde_json::from_str(&stdout(&posefix_ok(&["eval", s(&out), "--json"]))).unwrap();
        assert!(
            eval["corrected"]["matched"].as_u64().unwrap() > 350,
            "{method}"
        );
        let tum = |which: &str| {
            let file = dir.join(format!("{method}.{which}.tum"));
            posefix_ok(&[
                "export",
                s(&out),
                "--format",
                "tum",
                "--which",
                which,
                "-o",
                s(&file),
            ]);
            file
        };
        let truth = tum("truth");
        for (which, topic) in [
            ("corrected", "/posefix/pose"),
            ("odometry", "/posefix/odometry"),
        ] {
            let ours = &eval[which]["ape"]["translation_m"];
            let file = tum(which);
            let from_tum = evo_ape(&dir, which, &["tum", s(&truth), s(&file)]);
            assert_same_ape(&format!("{method} {which}, TUM"), &from_tum, ours);
            let from_bag = evo_ape(&dir, which, &["bag2", s(&out), "/ground_truth", topic]);
            assert_same_ape(
                &format!("{method} {which}, {topic} in the MCAP"),
                &from_bag,
                ours,
            );
        }
    }
}
