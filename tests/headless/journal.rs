//! Crash safety of the autosave journal: a child process journals edits until it is killed with
//! SIGKILL; recovery then has every edit older than 1 s before the kill. Cut-off and damaged
//! tails are ignored with a warning; saving the sidecar restarts the journal.
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tourlabel::annotate::{History, LabelLayers, PaintOptions};
use tourlabel::io::label_files::{
    journal_has_recoverable_edits, journal_path, read_journal, read_sidecar, recover, save_labels,
    write_sidecar, JournalWriter, LabelSidecar,
};
use tourlabel::labels::LabelTable;

const N: usize = 5000;
const CHILD_ENV: &str = "TOURLABEL_JOURNAL_CHILD_SIDECAR";

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
}

/// The k-th (1-based) deterministic edit: (indices, label).
fn edit(k: u64) -> (Vec<u32>, u32) {
    let count = (k % 50 + 1) as usize;
    let indices = (0..count as u64)
        .map(|j| ((k * 7919 + j * 104_729) % N as u64) as u32)
        .collect();
    (indices, (k % 11 + 1) as u32)
}

/// Apply edits 1..=k through the history, as the writer does.
fn labels_after(base: &[u32], k: u64) -> Vec<u32> {
    let mut layers = LabelLayers::from_ground_truth(base.to_vec()).unwrap();
    let mut h = History::new();
    for s in 1..=k {
        let (idx, label) = edit(s);
        h.paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
            .unwrap();
    }
    layers.ground_truth().to_vec()
}

fn new_sidecar(path: &Path) -> LabelSidecar {
    let table = LabelTable::builtin().labels().to_vec();
    let base: Vec<u32> = (0..N as u32).map(|i| i % 3).collect();
    let generation = save_labels(path, &base, None, &table, 0, None).unwrap();
    let saved = read_sidecar(path).unwrap();
    assert_eq!(saved.generation, generation);
    saved
}

/// Not a test on its own: the writer process of `sigkill_loses_at_most_the_last_second`.
/// Journals one edit every 5 ms forever, printing `op <seq> <unix ms>` after each append.
#[test]
#[ignore]
fn journal_child() {
    let Some(sidecar) = std::env::var_os(CHILD_ENV) else {
        eprintln!("journal_child only runs as the child of sigkill_loses_at_most_the_last_second");
        return;
    };
    let sidecar = std::path::PathBuf::from(sidecar);
    let saved = read_sidecar(&sidecar).unwrap();
    let mut layers = LabelLayers::from_ground_truth(saved.labels.clone()).unwrap();
    let mut history = History::new();
    let mut journal = JournalWriter::create(&journal_path(&sidecar), saved.generation).unwrap();
    let mut out = std::io::stdout();
    for k in 1u64.. {
        let (idx, label) = edit(k);
        if let Some(change) = history
            .paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
            .unwrap()
        {
            journal.append("brush", &change).unwrap();
        }
        writeln!(out, "op {k} {}", now_ms()).unwrap();
        out.flush().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn sigkill_loses_at_most_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar_file = dir.path().join("cloud.ply.labels");
    let saved = new_sidecar(&sidecar_file);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "journal::journal_child",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &sidecar_file)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ops: Arc<Mutex<Vec<(u64, u64)>>> = Arc::default();
    let reader = {
        let ops = Arc::clone(&ops);
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let mut f = line.split_whitespace();
                if f.next() == Some("op") {
                    let seq = f.next().unwrap().parse().unwrap();
                    let ms = f.next().unwrap().parse().unwrap();
                    ops.lock().unwrap().push((seq, ms));
                }
            }
        })
    };
    let started = Instant::now();
    while ops.lock().unwrap().is_empty() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the journal child never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_secs(2));
    let kill_ms = now_ms();
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    reader.join().unwrap();
    let ops = ops.lock().unwrap().clone();
    assert!(
        ops.len() > 100,
        "the child journaled only {} edits",
        ops.len()
    );

    let (labels, report) = recover(&sidecar_file, &journal_path(&sidecar_file)).unwrap();
    let applied = report.ops_applied as u64;
    for &(seq, ms) in &ops {
        if ms + 1000 < kill_ms {
            assert!(
                seq <= applied,
                "edit {seq} made {} ms before the kill was lost (recovered {applied})",
                kill_ms - ms
            );
        }
    }
    assert_eq!(
        labels,
        labels_after(&saved.labels, applied),
        "recovered labels differ from the first {applied} edits"
    );
    if report.truncated_tail {
        assert!(report.warning.is_some());
    }
}

fn journal_with_edits(dir: &Path, edits: u64) -> (std::path::PathBuf, LabelSidecar) {
    let sidecar_file = dir.join("labels.tourlabel");
    let saved = new_sidecar(&sidecar_file);
    let mut layers = LabelLayers::from_ground_truth(saved.labels.clone()).unwrap();
    let mut h = History::new();
    let mut j = JournalWriter::create(&journal_path(&sidecar_file), saved.generation).unwrap();
    for k in 1..=edits {
        let (idx, label) = edit(k);
        let ch = h
            .paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
            .unwrap()
            .unwrap();
        j.append("brush", &ch).unwrap();
    }
    drop(j);
    (sidecar_file, saved)
}

#[test]
fn truncated_tail_is_ignored_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (sidecar_file, saved) = journal_with_edits(dir.path(), 10);
    let jp = journal_path(&sidecar_file);
    let (full, report) = recover(&sidecar_file, &jp).unwrap();
    assert_eq!(report.ops_applied, 10);
    assert!(!report.truncated_tail && report.warning.is_none());
    assert_eq!(full, labels_after(&saved.labels, 10));

    let bytes = std::fs::read(&jp).unwrap();
    for cut in [3usize, 9, 40] {
        std::fs::write(&jp, &bytes[..bytes.len() - cut]).unwrap();
        let (labels, report) = recover(&sidecar_file, &jp).unwrap();
        assert_eq!(report.ops_applied, 9, "cut {cut}");
        assert!(report.truncated_tail);
        let warning = report.warning.unwrap();
        assert!(warning.contains("labels.tourlabel.journal"), "{warning}");
        assert_eq!(labels, labels_after(&saved.labels, 9));
    }
}

#[test]
fn damaged_record_stops_replay_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (sidecar_file, saved) = journal_with_edits(dir.path(), 10);
    let jp = journal_path(&sidecar_file);
    let contents = read_journal(&jp).unwrap();
    assert_eq!(contents.records.len(), 10);
    // Find the start of record 6 by walking the length fields, then damage its payload.
    let mut bytes = std::fs::read(&jp).unwrap();
    let mut pos = 24;
    for _ in 0..5 {
        let len = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        pos += 8 + len;
    }
    bytes[pos + 20] ^= 0x55;
    std::fs::write(&jp, &bytes).unwrap();
    let (labels, report) = recover(&sidecar_file, &jp).unwrap();
    assert_eq!(report.ops_applied, 5);
    assert!(report.truncated_tail);
    assert!(report.warning.unwrap().contains("checksum"));
    assert_eq!(labels, labels_after(&saved.labels, 5));
}

#[test]
fn edits_reach_the_disk_within_one_second_without_an_explicit_flush() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar_file = dir.path().join("labels.tourlabel");
    let saved = new_sidecar(&sidecar_file);
    let jp = journal_path(&sidecar_file);
    let mut j = JournalWriter::create(&jp, saved.generation).unwrap();
    let mut layers = LabelLayers::from_ground_truth(saved.labels.clone()).unwrap();
    let mut h = History::new();
    let (idx, label) = edit(1);
    let ch = h
        .paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
        .unwrap()
        .unwrap();
    j.append("brush", &ch).unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    assert_eq!(
        read_journal(&jp).unwrap().records.len(),
        1,
        "the edit was not on disk after 1 s"
    );
    assert!(journal_has_recoverable_edits(&jp, saved.generation));
    drop(j);
}

#[test]
fn saving_restarts_the_journal_and_a_stale_journal_is_not_replayed() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar_file = dir.path().join("labels.tourlabel");
    let saved = new_sidecar(&sidecar_file);
    let jp = journal_path(&sidecar_file);
    let mut j = JournalWriter::create(&jp, saved.generation).unwrap();
    let mut layers = LabelLayers::from_ground_truth(saved.labels.clone()).unwrap();
    let mut h = History::new();
    for k in 1..=3 {
        let (idx, label) = edit(k);
        let ch = h
            .paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
            .unwrap()
            .unwrap();
        j.append("brush", &ch).unwrap();
    }
    let table = LabelTable::builtin().labels().to_vec();
    let g2 = save_labels(
        &sidecar_file,
        layers.ground_truth(),
        None,
        &table,
        saved.generation,
        Some(&mut j),
    )
    .unwrap();
    assert_ne!(g2, saved.generation);
    assert_eq!(j.generation(), g2);
    assert!(!journal_has_recoverable_edits(&jp, g2));
    assert!(read_journal(&jp).unwrap().records.is_empty());
    // Two more edits after the save are replayed onto the saved labels.
    for k in 4..=5 {
        let (idx, label) = edit(k);
        let ch = h
            .paint(&mut layers, &idx, label, PaintOptions::default(), "brush")
            .unwrap()
            .unwrap();
        j.append("brush", &ch).unwrap();
    }
    j.flush().unwrap();
    let (labels, report) = recover(&sidecar_file, &jp).unwrap();
    assert_eq!(report.ops_applied, 2);
    assert_eq!(labels, layers.ground_truth());
    drop(j);

    // A crash after writing a newer sidecar but before restarting the journal: the journal of
    // the older save is ignored with a warning, the sidecar already holds its edits.
    let newer = LabelSidecar {
        generation: g2 + 1,
        labels: layers.ground_truth().to_vec(),
        point_ids: None,
        table,
    };
    write_sidecar(&sidecar_file, &newer).unwrap();
    let (labels, report) = recover(&sidecar_file, &jp).unwrap();
    assert_eq!(report.ops_applied, 0);
    assert!(report.warning.unwrap().contains("belongs to save"));
    assert_eq!(labels, layers.ground_truth());
}

/// The UI thread never waits for the disk: with every sync taking 500 ms (a slow-disk double),
/// appends made while the flush thread is syncing still return at once, and every record still
/// reaches the file. Before the flush thread released the lock for its sync, an append could
/// wait the whole 500 ms.
#[test]
fn appends_never_wait_for_a_slow_disk() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar_file = dir.path().join("labels.tourlabel");
    let saved = new_sidecar(&sidecar_file);
    let jp = journal_path(&sidecar_file);
    let mut j = JournalWriter::create(&jp, saved.generation).unwrap();
    j.simulate_slow_disk(Duration::from_millis(500));
    let started = std::time::Instant::now();
    let mut worst = Duration::ZERO;
    let mut appended = 0usize;
    // 1.6 s of edits: the flush thread syncs (500 ms each) about three times meanwhile.
    while started.elapsed() < Duration::from_millis(1600) {
        let indices: Vec<u32> = (0..64).map(|i| (appended as u32 * 7 + i) % 1000).collect();
        let t = std::time::Instant::now();
        j.append_labels(
            "brush",
            &indices,
            tourlabel::annotate::NewLabels::Uniform(3),
        )
        .unwrap();
        worst = worst.max(t.elapsed());
        appended += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    println!("worst append latency with a 500 ms sync: {worst:?} over {appended} appends");
    // Under 1 ms measured here; the bound leaves room for a loaded test machine's scheduler,
    // and is far below the 500 ms an append waited behind a sync before.
    assert!(
        worst < Duration::from_millis(50),
        "an append waited {worst:?}"
    );
    j.flush().unwrap();
    assert_eq!(read_journal(&jp).unwrap().records.len(), appended);
    drop(j);
}
