//! Throughput benchmark of `posefix run` against real baselines, in one run on one machine.
//!
//! ```sh
//! cargo bench --bench throughput                 # 20,000 and 200,000 scans
//! cargo bench --bench throughput -- --scans 2000 # a quick look
//! ```
//!
//! Makes the logs with `posefix simulate` (cached under `target/bench-logs/`), reads each once
//! to put it in the page cache, then times, each as its own process (wall time, CPU time and
//! peak RSS from `wait4`), round-robin, the best of `--runs` (default 3; five times that for
//! logs under 50,000 scans) for each, into a file that does not exist yet (the previous output
//! is removed, untimed):
//!
//! * `file copy`: a plain copy of the file;
//! * `mcap copy`: every record through the mcap crate's reader and `Writer` (re-chunked, zstd:
//!   what `mcap filter` does);
//! * `read+decode`: the mcap crate reads the log and every scan is decoded, one thread (the
//!   limit of the job);
//! * `decode+detect -j2`: the least a side file does, on two threads: decompress every chunk,
//!   decode its scans and odometry, detect the cylinders; nothing paired, encoded or written;
//! * `posefix` with `--threads 1` and `--threads 2` (full output), and `--only-new` (a side file),
//!   and `--method lecture` at both thread counts (the robust method is the default).
//!
//! and prints a table, the ratios issue 4 asks for (ratio 4, the per-scan cost of the large log
//! over the small one, from rounds that interleave the two, not from the table's rows, which
//! are minutes apart), issue 15's (the robust method against the lecture's, from pairs of runs
//! back to back), and posefix's peak RSS (below 64 MiB, and not growing from the small
//! log to the large one).

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use posefix::codec::ros2::{LaserScan, Message};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn posefix_bin() -> PathBuf {
    // target/release/deps/throughput-xxxx → target/release/posefix
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join("posefix");
    assert!(
        bin.exists(),
        "build the binary first: cargo build --release ({} missing)",
        bin.display()
    );
    bin
}

/// Feeds a file through the mcap crate's sans-I/O reader, chunks decompressed.
fn for_each_record(path: &Path, mut f: impl FnMut(Record<'_>)) {
    let mut file = std::io::BufReader::with_capacity(1 << 20, std::fs::File::open(path).unwrap());
    let mut reader = LinearReader::new_with_options(LinearReaderOptions::default());
    while let Some(event) = reader.next_event() {
        match event.unwrap() {
            LinearReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n)).unwrap();
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                f(mcap::parse_record(opcode, data).unwrap())
            }
        }
    }
}

/// Baseline: the mcap crate reads every record and decodes every scan, on one thread.
fn read_decode(input: &Path) {
    let mut scan_channels = std::collections::HashSet::new();
    let mut scan_schemas = std::collections::HashSet::new();
    let (mut scans, mut beams) = (0u64, 0u64);
    for_each_record(input, |r| match r {
        Record::Schema { header, .. } if header.name.ends_with("LaserScan") => {
            scan_schemas.insert(header.id);
        }
        Record::Channel(c) if scan_schemas.contains(&c.schema_id) => {
            scan_channels.insert(c.id);
        }
        Record::Message { header, data } if scan_channels.contains(&header.channel_id) => {
            let s = LaserScan::decode(&data).unwrap();
            scans += 1;
            beams += s.ranges.len() as u64;
        }
        _ => {}
    });
    assert!(scans > 0 && beams > 0);
}

/// The ids of a log's scan and odometry channels, from its summary section
/// ([`peek_summary`](posefix::io::source::peek_summary)).
fn scan_and_odom_channels(path: &Path) -> (Vec<u16>, Vec<u16>) {
    let peek = posefix::io::source::peek_summary(path, "").expect("the log has a summary");
    let name = |id: u16| {
        peek.schemas
            .iter()
            .find(|s| s.id == id)
            .map(|s| s.name.as_str())
    };
    let of = |ty: &str| -> Vec<u16> {
        let ids = peek
            .channels
            .iter()
            .filter(|c| name(c.schema_id) == Some(ty));
        ids.map(|c| c.id).collect()
    };
    let (scans, odom) = (of("sensor_msgs/msg/LaserScan"), of("nav_msgs/msg/Odometry"));
    assert!(!scans.is_empty() && !odom.is_empty());
    (scans, odom)
}

/// The least any side file does, as a baseline: posefix's reader hands every chunk to two
/// threads, which decompress it, decode its scans and odometry, and detect the cylinders in
/// every scan. Nothing is paired, aligned, encoded or written.
fn decode_detect(input: &Path) {
    use posefix::io::{chunk, source::Source};
    use std::sync::{mpsc, Mutex};
    let (scan_channels, odom_channels) = scan_and_odom_channels(input);
    let (send, receive) = mpsc::sync_channel::<Vec<u8>>(4);
    let receive = Mutex::new(receive);
    let cylinders = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let (mut content, mut found) = (Vec::new(), 0usize);
                    let mut zstd = zstd::bulk::Decompressor::new().unwrap();
                    let params = posefix::core::detect::DetectParams::default();
                    loop {
                        let Ok(body) = receive.lock().unwrap().recv() else {
                            return found;
                        };
                        let Record::Chunk { header, data } =
                            mcap::parse_record(mcap::records::op::CHUNK, &body).unwrap()
                        else {
                            unreachable!()
                        };
                        chunk::decompress_into(&header, &data, &mut content, Some(&mut zstd))
                            .unwrap();
                        for record in chunk::parse(&content).unwrap().records {
                            let Record::Message { header, data } = record else {
                                continue;
                            };
                            if scan_channels.contains(&header.channel_id) {
                                let scan = posefix::family::ros2::decode_scan(&data).unwrap();
                                found += posefix::core::detect::detect(
                                    &scan.ranges,
                                    &scan.beams,
                                    &params,
                                )
                                .len();
                            } else if odom_channels.contains(&header.channel_id) {
                                posefix::family::ros2::decode_odometry(&data).unwrap();
                            }
                        }
                    }
                })
            })
            .collect();
        let mut source = Source::open(input).unwrap();
        let ended = source
            .for_each_raw(
                |opcode, body, _| -> Result<(), posefix::io::source::SourceError> {
                    if opcode == mcap::records::op::CHUNK {
                        send.send(std::mem::take(body)).unwrap();
                    }
                    Ok(())
                },
            )
            .unwrap();
        assert!(ended.is_none(), "{ended:?}");
        drop(send);
        workers
            .into_iter()
            .map(|w| w.join().unwrap())
            .sum::<usize>()
    });
    assert!(cylinders > 0);
}

/// Baseline: every record through the mcap crate's `Writer`, re-chunked and zstd-compressed.
fn mcap_copy(input: &Path, output: &Path) {
    let out = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    let mut w: Option<mcap::Writer<_>> = None;
    let mut out = Some(out);
    for_each_record(input, |r| {
        if let Record::Header(h) = &r {
            w = Some(
                mcap::WriteOptions::new()
                    .profile(&h.profile)
                    .create(out.take().unwrap())
                    .unwrap(),
            );
            return;
        }
        let w = w.as_mut().unwrap();
        match r {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .unwrap();
            }
            Record::Channel(c) => {
                w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .unwrap();
            }
            Record::Message { header, data } => w.write_to_known_channel(&header, &data).unwrap(),
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .unwrap(),
            Record::Metadata(m) => w.write_metadata(&m).unwrap(),
            _ => {}
        }
    });
    w.unwrap().finish().unwrap();
}

/// One measured process.
#[derive(Clone, Copy)]
struct Measured {
    wall: f64,
    cpu: f64,
    max_rss_kib: i64,
}

// the child is reaped by wait4 below (for its rusage), not by Child::wait
#[allow(clippy::zombie_processes)]
fn measure(cmd: &mut Command) -> Measured {
    let started = Instant::now();
    let child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waiting for our own child with valid out-pointers
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    let wall = started.elapsed().as_secs_f64();
    assert_eq!(pid, child.id() as i32);
    let exited = libc::WIFEXITED(status) && matches!(libc::WEXITSTATUS(status), 0 | 3);
    assert!(exited, "{cmd:?} failed with status {status}");
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    Measured {
        wall,
        cpu: t(usage.ru_utime) + t(usage.ru_stime),
        max_rss_kib: usage.ru_maxrss,
    }
}

/// Removes the output of the previous run, if any (outside the timed part).
fn remove_output(out: &Path) {
    match std::fs::remove_file(out) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => panic!("cannot remove {}: {e}", out.display()),
    }
}

fn log_for(scans: usize) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-logs");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("sim-{scans}.mcap"));
    if !path.exists() {
        eprintln!("making {} with posefix simulate ...", path.display());
        let tmp = path.with_extension("tmp.mcap");
        let s = scans.to_string();
        measure(Command::new(posefix_bin()).args([
            "simulate",
            "-o",
            tmp.to_str().unwrap(),
            "--scans",
            &s,
            "--seed",
            "1",
        ]));
        std::fs::rename(&tmp, &path).unwrap();
    }
    // into the page cache
    std::io::copy(
        &mut std::fs::File::open(&path).unwrap(),
        &mut std::io::sink(),
    )
    .unwrap();
    path
}

/// The wall time of one `posefix run LOG -o OUT -q --threads 2 EXTRA` into a fresh output.
fn wall_j2(posefix: &Path, log: &Path, out: &Path, extra: &[&str]) -> f64 {
    run_j2(posefix, log, out, extra).wall
}

/// One `posefix run LOG -o OUT -q --threads 2 EXTRA` into a fresh output, measured.
fn run_j2(posefix: &Path, log: &Path, out: &Path, extra: &[&str]) -> Measured {
    remove_output(out);
    let mut c = Command::new(posefix);
    c.arg("run")
        .arg(log)
        .arg("-o")
        .arg(out)
        .args(["-q", "--threads", "2"])
        .args(extra);
    measure(&mut c)
}

/// Ratio 4, measured in interleaved rounds: in each, one run of the large log at `--threads 2`,
/// then as many runs of the small one as make the same number of scans, so that both meet the
/// same spells of a host whose speed drifts (the table's rows are minutes apart). Returns the
/// per-scan cost ratio, large over small, of every round, sorted.
fn per_scan_ratios(
    posefix: &Path,
    (small, small_log): (usize, &Path),
    (big, big_log): (usize, &Path),
    out: &Path,
    rounds: usize,
) -> Vec<f64> {
    let run = |log: &Path| wall_j2(posefix, log, out, &[]);
    let k = (big / small).max(1);
    let mut ratios: Vec<f64> = (0..rounds)
        .map(|_| {
            let big_cost = run(big_log) / big as f64;
            let small_cost = (0..k).map(|_| run(small_log)).sum::<f64>() / (k * small) as f64;
            big_cost / small_cost
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    ratios
}

/// The robust method against the lecture's, in interleaved pairs: in each round one run of
/// each at `--threads 2` on the same log, back to back (the lecture first in even rounds, the
/// robust method in odd ones), so that both meet the same spell of the host (the best of each
/// row, minutes apart, can favour either). Returns every round's ratios, robust over lecture,
/// of the wall times and of the CPU times, each sorted.
fn method_ratios(posefix: &Path, log: &Path, out: &Path, rounds: usize) -> (Vec<f64>, Vec<f64>) {
    let lecture = || run_j2(posefix, log, out, &["--method", "lecture"]);
    let robust = || run_j2(posefix, log, out, &[]);
    let (mut wall, mut cpu): (Vec<f64>, Vec<f64>) = (0..rounds)
        .map(|round| {
            let (l, r) = if round % 2 == 0 {
                let l = lecture();
                (l, robust())
            } else {
                let r = robust();
                (lecture(), r)
            };
            (r.wall / l.wall, r.cpu / l.cpu)
        })
        .unzip();
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    (wall, cpu)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // child modes: the baselines as processes of their own
    if let Some(i) = args.iter().position(|a| a == "--baseline") {
        let (name, input) = (&args[i + 1], Path::new(&args[i + 2]));
        match name.as_str() {
            "read-decode" => read_decode(input),
            "decode-detect" => decode_detect(input),
            "mcap-copy" => mcap_copy(input, Path::new(&args[i + 3])),
            "file-copy" => {
                std::fs::copy(input, &args[i + 3]).unwrap();
            }
            other => panic!("unknown baseline {other}"),
        }
        return;
    }
    let sizes: Vec<usize> = match args.iter().position(|a| a == "--scans") {
        Some(i) => args[i + 1].split(',').map(|s| s.parse().unwrap()).collect(),
        None => vec![20_000, 200_000],
    };
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .map_or(3, |i| args[i + 1].parse().unwrap());
    let me = std::env::current_exe().unwrap();
    let posefix = posefix_bin();
    let out_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let out = out_dir.join("out.mcap");
    let o = out.to_str().unwrap();

    let mut table: BTreeMap<usize, Vec<(&str, Measured)>> = BTreeMap::new();
    for &scans in &sizes {
        let log = log_for(scans);
        let l = log.to_str().unwrap();
        let bytes = std::fs::metadata(&log).unwrap().len();
        let base = |name: &str| {
            let mut c = Command::new(&me);
            c.args(["--baseline", name, l, o]);
            c
        };
        let pf = |extra: &[&str]| {
            let mut c = Command::new(&posefix);
            c.args(["run", l, "-o", o, "-q"]).args(extra);
            c
        };
        let mut commands: Vec<(&str, Command)> = vec![
            ("file copy", base("file-copy")),
            ("mcap copy", base("mcap-copy")),
            ("read+decode", base("read-decode")),
            ("decode+detect -j2", base("decode-detect")),
            ("posefix -j1", pf(&["--threads", "1"])),
            ("posefix -j2", pf(&["--threads", "2"])),
            ("posefix side", pf(&["--threads", "2", "--only-new"])),
            (
                "posefix lecture -j2",
                pf(&["--threads", "2", "--method", "lecture"]),
            ),
            (
                "posefix lecture -j1",
                pf(&["--threads", "1", "--method", "lecture"]),
            ),
        ];
        // round-robin, the best of each: a machine whose speed drifts (a shared host) then
        // slows every row alike instead of the rows measured during a slow spell
        let mut rows: Vec<(&str, Measured)> = Vec::new();
        // a run of a small log lasts a fifth of a second, where one slow spell of the host
        // decides the row: small logs get five times the rounds
        let rounds = if scans < 50_000 { 5 * runs } else { runs };
        eprintln!(
            "{scans} scans, {:.1} MB: measuring, best of {rounds} ...",
            bytes as f64 / 1e6
        );
        for _ in 0..rounds {
            for (k, (name, cmd)) in commands.iter_mut().enumerate() {
                // every run writes a new file: replacing the last run's output would time the
                // filesystem freeing its blocks (0.25 s for posefix's 445 MB on this ext4
                // mounted with `discard`, paid in rename or in O_TRUNC) along with the run
                remove_output(&out);
                let m = measure(cmd);
                match rows.get_mut(k) {
                    None => rows.push((name, m)),
                    Some((_, b)) if m.wall < b.wall => *b = m,
                    Some(_) => {}
                }
            }
        }
        println!("\n{scans} scans ({:.0} MB log)", bytes as f64 / 1e6);
        println!("| run | wall s | CPU s | peak RSS MiB | scans/s |");
        println!("|---|---:|---:|---:|---:|");
        for (name, m) in &rows {
            println!(
                "| {name} | {:.3} | {:.3} | {:.1} | {:.0} |",
                m.wall,
                m.cpu,
                m.max_rss_kib as f64 / 1024.0,
                scans as f64 / m.wall
            );
        }
        table.insert(scans, rows);
    }
    let get = |scans: usize, name: &str| {
        table[&scans]
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap()
            .1
            .wall
    };
    let big = *sizes.iter().max().unwrap();
    println!("\nratios ({big} scans; goals in brackets)");
    let ratio = |label: &str, v: f64, goal: &str, ok: bool| {
        println!(
            "| {label} | {v:.2} | {goal} | {} |",
            if ok { "ok" } else { "MISSED" }
        );
    };
    println!("| ratio | value | goal | |\n|---|---:|---|---|");
    let r1 = get(big, "mcap copy") / get(big, "posefix -j2");
    ratio("mcap copy / posefix", r1, ">= 4", r1 >= 4.0);
    let r2 = get(big, "posefix -j2") / get(big, "read+decode");
    ratio("posefix / read+decode", r2, "<= 2.5", r2 <= 2.5);
    let r3 = get(big, "posefix -j1") / get(big, "posefix -j2");
    ratio("threads 1 / threads 2", r3, ">= 1.7", r3 >= 1.7);
    // the robust method (the default) against the lecture's: from the rows, and from pairs of
    // runs back to back (the figure the goal is read from)
    let rm = get(big, "posefix -j2") / get(big, "posefix lecture -j2");
    println!("| (robust / lecture -j2, from the rows' best runs) | {rm:.2} | | |");
    // eleven pairs by default: a pair's ratio moves by 10 % and more on a shared host
    let rounds = 4 * runs - 1;
    let (m, cpu) = method_ratios(&posefix, &log_for(big), &out, rounds);
    let rm = m[m.len() / 2];
    ratio(
        &format!(
            "robust / lecture (-j2; median of {rounds} interleaved pairs, {:.2}-{:.2})",
            m[0],
            m[m.len() - 1]
        ),
        rm,
        "<= 1.10",
        rm <= 1.10,
    );
    // not the goal's measure, but less moved by how the threads meet the host's other load
    println!(
        "| (robust / lecture CPU time, the same pairs: median, {:.2}-{:.2}) | {:.2} | | |",
        cpu[0],
        cpu[cpu.len() - 1],
        cpu[cpu.len() / 2]
    );
    // issue 15: the robust method at most 1.5x the one-thread read and decode
    ratio(
        "posefix -j2 (robust) / read+decode",
        r2,
        "<= 1.5",
        r2 <= 1.5,
    );
    if sizes.len() >= 2 {
        let small = *sizes.iter().min().unwrap();
        let rounds = 2 * runs + 1;
        let (small_log, big_log) = (log_for(small), log_for(big));
        let r = per_scan_ratios(&posefix, (small, &small_log), (big, &big_log), &out, rounds);
        let r4 = r[r.len() / 2];
        ratio(
            &format!(
                "per-scan cost {big} / {small} (-j2; median of {rounds} interleaved rounds, {:.2}-{:.2})",
                r[0],
                r[r.len() - 1]
            ),
            r4,
            "within 0.9..1.1",
            (0.9..=1.1).contains(&r4),
        );
    }
    let r5 = get(big, "posefix side") / get(big, "read+decode");
    ratio("side file / read+decode", r5, "<= 0.8", r5 <= 0.8);
    // not a goal: the least a side file does, measured; ratio 5 cannot be lower than this
    let floor = get(big, "decode+detect -j2") / get(big, "read+decode");
    println!("| (decode+detect -j2 / read+decode: the floor under ratio 5) | {floor:.2} | | |");
    // memory: bounded, and not growing with the log
    let rss = |scans: usize| {
        table[&scans]
            .iter()
            .filter(|(n, _)| n.starts_with("posefix"))
            .map(|(_, m)| m.max_rss_kib as f64 / 1024.0)
            .fold(0.0, f64::max)
    };
    let peak = rss(big);
    println!(
        "| peak RSS of posefix, {big} scans (MiB) | {peak:.1} | < 64 | {} |",
        if peak < 64.0 { "ok" } else { "MISSED" }
    );
    if sizes.len() >= 2 {
        let small = *sizes.iter().min().unwrap();
        let growth = peak / rss(small);
        ratio(
            &format!("peak RSS {big} / {small}"),
            growth,
            "<= 1.25 (no growth)",
            growth <= 1.25,
        );
    }
}
