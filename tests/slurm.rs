//! The Slurm recipe against a real Slurm: `scripts/slurm/test-local.sh` starts a one-node
//! cluster on localhost (installing Debian's slurm-wlm daemons and munge where missing, as
//! `.ci/run` does), submits a 4-shard atlas with `scripts/slurm/submit.sh`, chains the merge
//! with `--dependency=afterok`, checks the merged atlas against the unsharded run byte for byte
//! and stops the daemons it started. About 15 s once the packages are there.

#[test]
fn the_slurm_array_recipe_merges_to_the_unsharded_atlas() {
    let out = std::process::Command::new("bash")
        .arg("scripts/slurm/test-local.sh")
        .arg(env!("CARGO_BIN_EXE_stickslip"))
        .output()
        .expect("bash runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("the merged atlas equals the unsharded one byte for byte"),
        "{text}"
    );
    // The timings line, for the log of a CI run.
    for line in text.lines().filter(|l| l.starts_with("slurm-local:")) {
        println!("{line}");
    }
}
