//! `results.jsonl`, the batch's record: one line per model as it ends, appended and flushed at
//! once, so a batch that is killed keeps every line it finished. Reading it back serves
//! `--resume` (what is done already) and `--summary` (the table of one or many shards).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The file a batch records into, in its output folder.
pub(crate) const RESULTS: &str = "results.jsonl";

/// How a model's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum Status {
    /// A verified cage was written (exit 0).
    Ok,
    /// The cage failed verification, or the pipeline failed inside (exit 1).
    Failed,
    /// The model or the flags were refused (exit 2), or the file could not be read.
    BadInput,
    /// Killed after `--timeout` seconds.
    Timeout,
    /// Ended by a signal (an abort inside CGAL, a segfault, the out-of-memory killer) or a
    /// panic: a bug, or a limit of the machine.
    Crashed,
}

impl Status {
    pub(crate) const ALL: [Status; 5] = [
        Status::Ok,
        Status::Failed,
        Status::BadInput,
        Status::Timeout,
        Status::Crashed,
    ];

    /// A status worth another try on `--resume`: the model itself may be fine.
    pub(crate) fn retried(self) -> bool {
        matches!(self, Status::Timeout | Status::Crashed)
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::BadInput => "bad-input",
            Status::Timeout => "timeout",
            Status::Crashed => "crashed",
        }
    }
}

/// One line of `results.jsonl`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Line {
    /// The input path, as listed.
    pub(crate) input: String,
    /// Its size in bytes (`null` when it could not be read).
    pub(crate) bytes: Option<u64>,
    /// Its content hash, "fnv1a64:" and 16 hex digits (`null` when it could not be read).
    pub(crate) hash: Option<String>,
    /// The hash of the flags it was run with, "fnv1a64:" and 16 hex digits: every parameter
    /// in force (the pipeline's `CageParams`) and the other flags handed to `generate`. A
    /// record without one (an older batch) counts as made with other flags.
    #[serde(default)]
    pub(crate) params_hash: Option<String>,
    pub(crate) status: Status,
    /// The child's exit code (`null` for a signal or a timeout).
    pub(crate) exit_code: Option<i32>,
    /// The signal that ended the child, if one did.
    pub(crate) signal: Option<i32>,
    /// Wall-clock seconds of the child.
    pub(crate) seconds: f64,
    /// Peak resident memory of the child, MiB.
    pub(crate) peak_memory_mib: Option<f64>,
    /// The verified cage (`null` unless `ok`).
    pub(crate) cage: Option<String>,
    /// The child's JSON report, when it wrote one.
    pub(crate) report: Option<String>,
    /// The child's standard error.
    pub(crate) log: Option<String>,
    /// The report's `metrics`, when there is a report.
    pub(crate) metrics: Option<serde_json::Value>,
    /// The child's error line, or what ended it.
    pub(crate) message: Option<String>,
}

/// The record, open for appending.
pub(crate) struct Record {
    file: File,
}

impl Record {
    /// Opens (creating) `dir/results.jsonl` for appending; a last line cut short by a killed
    /// batch is ended first, so that the next line starts on its own.
    pub(crate) fn open(dir: &Path) -> std::io::Result<Record> {
        let path = dir.join(RESULTS);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .read(true)
            .open(path)?;
        // Only the last byte tells whether the last line was ended.
        let mut last = [b'\n'];
        if file.metadata()?.len() > 0 {
            file.seek(SeekFrom::End(-1))?;
            file.read_exact(&mut last)?;
        }
        let cut = last[0] != b'\n';
        if cut {
            file.write_all(b"\n")?;
        }
        Ok(Record { file })
    }

    /// Appends one line and flushes it to the file system.
    pub(crate) fn append(&mut self, line: &Line) -> std::io::Result<()> {
        let mut text = serde_json::to_string(line).expect("plain data serializes");
        text.push('\n');
        // One write per line: a line is either in the file whole or, if the batch dies inside
        // this call, cut short, and then skipped on reading.
        self.file.write_all(text.as_bytes())?;
        self.file.sync_data()
    }
}

/// The last line of each input in the records of `dirs` (a later line supersedes an earlier
/// one: a retry after a timeout, say). Lines that do not parse (cut short) are skipped.
pub(crate) fn read(dirs: &[PathBuf]) -> std::io::Result<BTreeMap<String, Line>> {
    let mut last = BTreeMap::new();
    for dir in dirs {
        let path = dir.join(RESULTS);
        let file = File::open(&path)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        for text in BufReader::new(file).lines() {
            if let Ok(line) = serde_json::from_str::<Line>(&text?) {
                last.insert(line.input.clone(), line);
            }
        }
    }
    Ok(last)
}

/// The table printed at the end of a batch and by `--summary`: the count of each status, the
/// slowest models, the largest volume ratios.
pub(crate) fn summary<'a>(lines: impl IntoIterator<Item = &'a Line>) -> String {
    let lines: Vec<&Line> = lines.into_iter().collect();
    let mut out = String::new();
    let total: f64 = lines.iter().map(|l| l.seconds).sum();
    out.push_str(&format!(
        "{} models, {:.1} s of model runs\n\nstatus      count\n",
        lines.len(),
        total
    ));
    for status in Status::ALL {
        let n = lines.iter().filter(|l| l.status == status).count();
        out.push_str(&format!("{:<11} {n:>5}\n", status.name()));
    }
    let mut slow = lines.clone();
    slow.sort_by(|a, b| b.seconds.total_cmp(&a.seconds).then(a.input.cmp(&b.input)));
    out.push_str("\nslowest                                   seconds  memory MiB  status\n");
    for l in slow.iter().take(5) {
        out.push_str(&format!(
            "{:<40} {:>8.2}  {:>10}  {}\n",
            shorten(&l.input, 40),
            l.seconds,
            l.peak_memory_mib.map_or("-".into(), |m| format!("{m:.0}")),
            l.status.name()
        ));
    }
    let ratio = |l: &Line| {
        l.metrics
            .as_ref()
            .and_then(|m| m.get("volume_ratio"))
            .and_then(|r| r.as_f64())
    };
    let mut loose: Vec<(&Line, f64)> = lines
        .iter()
        .filter(|l| l.status == Status::Ok)
        .filter_map(|l| ratio(l).map(|r| (*l, r)))
        .collect();
    loose.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.input.cmp(&b.0.input)));
    out.push_str("\nlargest volume ratios (ok cages)          ratio  cage V\n");
    for (l, r) in loose.iter().take(5) {
        let vertices = l
            .metrics
            .as_ref()
            .and_then(|m| m.get("cage_vertices"))
            .and_then(|v| v.as_u64());
        out.push_str(&format!(
            "{:<40} {r:>6.3}  {:>6}\n",
            shorten(&l.input, 40),
            vertices.map_or("-".into(), |v| v.to_string())
        ));
    }
    out
}

/// The end of `s`, at most `width` characters, with "..." in front when cut.
pub(crate) fn shorten(s: &str, width: usize) -> String {
    let n = s.chars().count();
    if n <= width {
        s.to_string()
    } else {
        let tail: String = s.chars().skip(n - (width - 3)).collect();
        format!("...{tail}")
    }
}
