//! The runner's promises: same seeds give byte-identical tables whatever the thread count, and an
//! interrupted sweep, resumed, gives the same tables as an uninterrupted one.

use std::path::Path;
use vicalib_experiments::job::Shard;
use vicalib_experiments::scenario::Scenario;
use vicalib_experiments::study::{merge, run_study, StudyOptions};

fn tiny() -> Scenario {
    Scenario::parse(
        "name = 'tiny'\nmotions = ['random', 'straight-line']\nsensing = ['local']\n\
         estimators = ['msckf', 'smoother']\nruns = 2\nduration = 4.0\n",
        "tiny.toml",
    )
    .unwrap()
}

fn options(threads: usize) -> StudyOptions {
    StudyOptions {
        runs: None,
        shard: Shard::ALL,
        threads: Some(threads),
        progress: false,
    }
}

fn tables(dir: &Path) -> Vec<Vec<u8>> {
    [
        "contrast.json",
        "contrast.csv",
        "contrast.md",
        "consistency.json",
        "consistency.csv",
        "null-information.csv",
        "consistency.md",
    ]
    .iter()
    .map(|f| std::fs::read(dir.join(f)).unwrap())
    .collect()
}

#[test]
fn tables_are_byte_identical_for_one_and_two_threads_and_after_a_resume() {
    let scenario = tiny();
    let root = tempfile::tempdir().unwrap();
    let one = root.path().join("one");
    let two = root.path().join("two");
    run_study(&scenario, &one, &options(1)).unwrap();
    run_study(&scenario, &two, &options(2)).unwrap();
    assert_eq!(tables(&one), tables(&two));

    // An interruption: two job records and the tables are lost; the rerun redoes exactly those.
    let jobs: Vec<_> = std::fs::read_dir(two.join("jobs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(jobs.len(), 8);
    for p in &jobs[..2] {
        std::fs::remove_file(p).unwrap();
    }
    std::fs::remove_file(two.join("contrast.md")).unwrap();
    run_study(&scenario, &two, &options(2)).unwrap();
    assert_eq!(tables(&one), tables(&two));

    // Shards run separately and merged give the same tables too.
    let shard = |i| StudyOptions {
        shard: Shard { index: i, count: 3 },
        ..options(1)
    };
    let dirs: Vec<_> = (1..=3)
        .map(|i| root.path().join(format!("shard{i}")))
        .collect();
    for (i, d) in dirs.iter().enumerate() {
        assert!(run_study(&scenario, d, &shard(i + 1)).unwrap().is_none());
    }
    let merged = root.path().join("merged");
    merge(&dirs, &merged).unwrap();
    assert_eq!(tables(&one), tables(&merged));
    assert!(merge(&dirs[..2], &root.path().join("partial"))
        .unwrap_err()
        .contains("no record"));
}

#[test]
fn a_directory_of_another_study_is_refused() {
    let root = tempfile::tempdir().unwrap();
    let scenario = tiny();
    run_study(
        &scenario,
        root.path(),
        &StudyOptions {
            runs: Some(1),
            ..options(2)
        },
    )
    .unwrap();
    let err = run_study(&scenario, root.path(), &options(2)).unwrap_err();
    assert!(err.contains("another study"), "{err}");
}
