//! `skinlod batch`: every model of a folder through one set of settings, each file in its
//! own worker process so that a crash, a time limit or a memory limit fails that file
//! alone; a manifest that a re-run reads to skip what is done.
//!
//! The batch itself (inputs, plan, manifest, report) is the library's
//! ([`skinlod_gltf::batch`]); this module is the worker pool: `--jobs` processes of this
//! binary (`skinlod batch-worker`, hidden), each given a request on stdin and answering
//! with its manifest line on stdout.

use crate::gltf_cmd::{parse_ratio, CommonArgs};
use crate::progress;
use anyhow::{bail, Context, Result};
use skinlod_gltf::batch::{self, BatchOptions, Input, ManifestLine, Planned, Status};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Options of `skinlod batch`.
#[derive(clap::Args, Debug)]
pub struct BatchArgs {
    /// Folder of models: every .glb and .gltf under it, recursively (hidden files and
    /// folders, and the output folder, are left out).
    #[arg(value_name = "SRC")]
    pub src: PathBuf,
    /// Output folder: each input's LODs at its relative path (`<stem>_lod<i>.glb` beside
    /// where it would be, or `<stem>.glb` with --ratio), plus manifest.jsonl, report.md
    /// and report.svg.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// One LOD per file keeping this fraction of every mesh (as `skinlod simplify --ratio`).
    #[arg(long, value_parser = parse_ratio, conflicts_with = "ratios")]
    pub ratio: Option<f64>,
    /// A LOD chain per file (as `skinlod lods --ratios`; default 0.5,0.25,0.1).
    #[arg(long, value_delimiter = ',', value_parser = parse_ratio)]
    pub ratios: Option<Vec<f64>>,
    /// Files simplified at once (default: the number of cores); each gets an equal share
    /// of the cores for its own threads, so the machine is not oversubscribed.
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Stop a file that takes longer than this many seconds (it fails; the rest go on).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub timeout: Option<f64>,
    /// Stop a file whose heap would grow past this (e.g. 4G, 512M; it fails, the rest go
    /// on). Counted by skinlod's own allocator, so it is the same on every machine.
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub common: CommonArgs,
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if !(t > 0.0 && t.is_finite()) {
        return Err(format!("timeout {s} must be a positive number of seconds"));
    }
    Ok(t)
}

/// `4G`, `512M`, `100k` or plain bytes (decimal units: 1G = 10^9 bytes, as `bench` reports).
fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, scale) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let scale = match c.to_ascii_lowercase() {
                'k' => 1e3,
                'm' => 1e6,
                'g' => 1e9,
                't' => 1e12,
                _ => return Err(format!("'{s}': expected a size like 4G, 512M or 100k")),
            };
            (&t[..i], scale)
        }
        _ => (t, 1.0),
    };
    let n: f64 = num
        .parse()
        .map_err(|_| format!("'{s}': expected a size like 4G, 512M or 100k"))?;
    if !(n > 0.0 && n.is_finite()) {
        return Err(format!("memory limit {s} must be positive"));
    }
    Ok((n * scale) as u64)
}

/// What the driver sends a worker on stdin.
#[derive(serde::Serialize, serde::Deserialize)]
struct Request {
    src: PathBuf,
    input: Input,
    options: BatchOptions,
    out: PathBuf,
    max_memory: Option<u64>,
}

/// `skinlod batch-worker`: one file, as the driver asked on stdin; its manifest line on
/// stdout. Ends with the driver: a batch killed leaves no worker behind.
pub fn run_worker() -> Result<()> {
    // SAFETY: prctl with PR_SET_PDEATHSIG only sets a signal for this process.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text)?;
    let request: Request = serde_json::from_str(&text).context("batch-worker: bad request")?;
    if let Some(bytes) = request.max_memory {
        batch::heap::set_heap_limit(bytes as usize);
    }
    let line = batch::run_one(&request.src, &request.input, &request.options, &request.out);
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{}", serde_json::to_string(&line)?)?;
    stdout.flush()?;
    Ok(())
}

/// Runs `skinlod batch`.
pub fn run(args: &BatchArgs) -> Result<()> {
    let start = Instant::now();
    let options = args
        .common
        .batch_options(args.ratio, args.ratios.as_deref());
    let planned = batch::prepare(&args.src, &args.output, &options).map_err(anyhow::Error::msg)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = args.jobs.unwrap_or(cores).max(1);
    let threads = (cores / jobs).max(1);

    let mut lines: Vec<Option<ManifestLine>> = vec![None; planned.len()];
    let mut queue = Vec::new();
    for (i, p) in planned.into_iter().enumerate() {
        match p {
            Planned::Run(input) => queue.push((i, input)),
            Planned::Skip(line) | Planned::Clash(line) => lines[i] = Some(line),
        }
    }
    // Largest first, so that a big file does not start last and run alone.
    queue.sort_by(|a, b| b.1.bytes.cmp(&a.1.bytes).then(a.0.cmp(&b.0)));

    let bar = progress::files_bar(args.common.quiet, lines.len() as u64);
    bar.set_position(lines.iter().filter(|l| l.is_some()).count() as u64);
    let queue = Arc::new(Mutex::new(queue.into_iter()));
    let (tx, rx) = mpsc::channel();
    let workers: Vec<_> = (0..jobs)
        .map(|_| {
            let (queue, tx) = (Arc::clone(&queue), tx.clone());
            let worker = Worker {
                src: args.src.clone(),
                out: args.output.clone(),
                options: options.clone(),
                threads,
                timeout: args.timeout,
                max_memory: args.max_memory,
            };
            std::thread::spawn(move || loop {
                let next = queue.lock().expect("queue lock").next();
                let Some((i, input)) = next else { break };
                if tx.send((i, worker.run(&input))).is_err() {
                    break;
                }
            })
        })
        .collect();
    drop(tx);
    for (i, line) in rx {
        batch::append_line(&args.output, &line).with_context(|| {
            format!(
                "cannot write {}",
                args.output.join(batch::MANIFEST).display()
            )
        })?;
        if line.status == Status::Failed && !args.common.quiet {
            bar.suspend(|| eprintln!("failed: {}", line.error.as_deref().unwrap_or("")));
        }
        lines[i] = Some(line);
        bar.inc(1);
    }
    for w in workers {
        let _ = w.join();
    }
    bar.finish_and_clear();

    let lines: Vec<ManifestLine> = lines
        .into_iter()
        .map(|l| l.expect("every input answered"))
        .collect();
    batch::write_manifest(&args.output, &lines)?;
    batch::write_report(&args.output, &lines)?;
    let count = |s: Status| lines.iter().filter(|l| l.status == s).count();
    let (ok, skipped, failed) = (
        count(Status::Ok),
        count(Status::Skipped),
        count(Status::Failed),
    );
    let manifest = args.output.join(batch::MANIFEST);
    let summary = format!(
        "batch: {} files: {ok} simplified, {skipped} skipped, {failed} failed ({})",
        lines.len(),
        manifest.display()
    );
    if args.common.json {
        let record = serde_json::json!({
            "files": lines.len(), "ok": ok, "skipped": skipped, "failed": failed,
            "manifest": manifest, "report": args.output.join(batch::REPORT),
            "jobs": jobs, "threads_per_job": threads,
            "seconds": start.elapsed().as_secs_f64(),
        });
        println!("{}", serde_json::to_string_pretty(&record)?);
    }
    if failed > 0 {
        bail!("{summary}");
    }
    if !args.common.quiet {
        eprintln!("{summary} in {:.1} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

/// How the driver runs one file: a child process with its share of the cores and limits.
struct Worker {
    src: PathBuf,
    out: PathBuf,
    options: BatchOptions,
    threads: usize,
    timeout: Option<f64>,
    max_memory: Option<u64>,
}

impl Worker {
    /// The manifest line of `input`: the worker's, or a failure saying why there is none.
    fn run(&self, input: &Input) -> ManifestLine {
        let start = Instant::now();
        let failed = |message: String| {
            ManifestLine::failed(input, &self.options, message, start.elapsed().as_secs_f64())
        };
        match self.child(input) {
            Ok(Answer::Line(line)) => *line,
            Ok(Answer::TimedOut(t)) => failed(batch::timeout_message(&self.src, input, t)),
            Ok(Answer::OverMemory(b)) => failed(batch::memory_message(&self.src, input, b)),
            Ok(Answer::Died(how)) => failed(batch::crash_message(&self.src, input, &how)),
            Err(e) => failed(batch::crash_message(&self.src, input, &format!("{e:#}"))),
        }
    }

    fn child(&self, input: &Input) -> Result<Answer> {
        let request = Request {
            src: self.src.clone(),
            input: input.clone(),
            options: self.options.clone(),
            out: self.out.clone(),
            max_memory: self.max_memory,
        };
        // This very binary: on Linux through /proc, which still names it after a rebuild
        // has replaced the file on disk in the middle of a batch.
        let proc_exe = std::path::Path::new("/proc/self/exe");
        let exe = if proc_exe.exists() {
            proc_exe.to_path_buf()
        } else {
            std::env::current_exe().context("cannot find the skinlod binary")?
        };
        let mut child = Command::new(exe)
            .arg("batch-worker")
            .env("RAYON_NUM_THREADS", self.threads.to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot start a worker")?;
        let mut stdin = child.stdin.take().expect("piped stdin");
        stdin.write_all(serde_json::to_string(&request)?.as_bytes())?;
        drop(stdin);
        let stdout = drain(child.stdout.take().expect("piped stdout"));
        let stderr = drain(child.stderr.take().expect("piped stderr"));
        let started = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if let Some(t) = self.timeout {
                if started.elapsed().as_secs_f64() > t {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Ok(Answer::TimedOut(t));
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let stdout = stdout.join().unwrap_or_default();
        let stderr = stderr.join().unwrap_or_default();
        if status.code() == Some(batch::heap::OVER_MEMORY_EXIT) {
            return Ok(Answer::OverMemory(self.max_memory.unwrap_or(0)));
        }
        if let Some(line) = stdout
            .lines()
            .find_map(|l| serde_json::from_str::<ManifestLine>(l).ok())
        {
            return Ok(Answer::Line(Box::new(line)));
        }
        let last = stderr.lines().last().unwrap_or("").trim().to_string();
        let how = {
            use std::os::unix::process::ExitStatusExt;
            match (status.code(), status.signal()) {
                (_, Some(sig)) => format!("signal {sig}"),
                (Some(code), _) => format!("exit code {code}"),
                _ => "no status".into(),
            }
        };
        Ok(Answer::Died(if last.is_empty() {
            how
        } else {
            format!("{how}: {last}")
        }))
    }
}

/// What became of a worker.
enum Answer {
    Line(Box<ManifestLine>),
    TimedOut(f64),
    OverMemory(u64),
    Died(String),
}

/// Reads `pipe` to its end on a thread (so neither pipe can fill and block the child).
fn drain(mut pipe: impl Read + Send + 'static) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = pipe.read_to_string(&mut s);
        s
    })
}
