//! `proxybuild bench`: prediction latency and throughput, instantiation (`--build`) or the language server (`--lsp`), medians against a baseline in the same run.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, print_out};
use proxybuild::num::Clamp;

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Timed repetitions per figure.
    #[arg(long, default_value_t = 50)]
    pub reps: usize,
    /// Faces of the single benchmark building: the generated building closest to this many faces
    /// and `--edges` edges.
    #[arg(long, default_value_t = 150)]
    pub faces: usize,
    /// Edges of the single benchmark building: about three a face, as a polygon mesh of flat
    /// facades has (the generated buildings' median is 2.6). The densest generated building of
    /// about `--faces` faces (round windows of up to 40 segments) is timed beside it.
    #[arg(long, default_value_t = 460)]
    pub edges: usize,
    /// Measure instantiation instead: NCR with and without the hard constraints over generated
    /// buildings, and a build of the building with about `--slots` active slots, end to end.
    #[arg(long)]
    pub build: bool,
    /// Generated buildings for the NCR figures (with --build; default 100), or of the generated
    /// tile (with --batch; default 900).
    #[arg(long)]
    pub buildings: Option<usize>,
    /// Active slots of the timed building (with --build).
    #[arg(long, default_value_t = 150)]
    pub slots: usize,
    /// Measure the language server instead: didOpen/didSave to publishDiagnostics on a real
    /// `proxybuild lsp` process, full and after one-pin edits.
    #[arg(long)]
    pub lsp: bool,
    /// Recipes for --lsp (default: examples/timber_house.proxy, examples/round_tower.proxy and,
    /// with the shared fixtures beside the clone, the 3,472-slot examples/zurich_block.proxy).
    #[arg(long)]
    pub recipe: Vec<PathBuf>,
    /// One-pin saves per server (with --lsp).
    #[arg(long, default_value_t = 10)]
    pub pins: usize,
    /// Measure the CityGML reader instead: a generated file of about this many megabytes (a
    /// city of LoD2 boxes), read streamed for one building, streamed whole, and from memory.
    #[arg(long, value_name = "MB")]
    pub citygml: Option<u64>,
    /// Measure `batch` instead: these tiles (CityJSON, CityJSONSeq, CityGML; default a generated
    /// 3D BAG-like LoD 2.2 tile of `--buildings` buildings) built with GLB and CityJSON out on
    /// `--jobs` threads, against one thread in the same run; stage times per building.
    #[arg(long, value_name = "TILE", num_args = 0..)]
    pub batch: Option<Vec<PathBuf>>,
    /// Worker threads for --batch, --sweep and --fuzz (default: the cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Sweep instead: every building of these files or folders (default: the shared fixtures,
    /// `PROXYBUILD_SHARED_DATA` or `../shared/data`) through `batch` in `--sweep-styles` styles
    /// at each of `--levels`: panics, timeouts, refusals, infeasible slots and NCR per style and
    /// level. Exit 1 on a panic or a timeout.
    #[arg(long, value_name = "PATH", num_args = 0..)]
    pub sweep: Option<Vec<PathBuf>>,
    /// Styles of a sweep (the first N of its list of 14).
    #[arg(long, default_value_t = 10)]
    pub sweep_styles: usize,
    /// A sweep's levels of detail.
    #[arg(long, value_delimiter = ',', default_value = "low,medium,high", value_parser = super::build::parse_detail)]
    pub levels: Vec<proxybuild::instantiate::Detail>,
    /// At medium and high, a sweep builds only every N-th of its styles (all at low).
    #[arg(long, default_value_t = 1)]
    pub sweep_sample: usize,
    /// Soak the whole build path instead: this many cases drawn from `--seed` (generated
    /// buildings deformed as real files are, any style, pins in and out of range, every level).
    /// Exit 1 on a finding.
    #[arg(long, value_name = "CASES")]
    pub fuzz: Option<usize>,
    /// The seed of `--fuzz`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The index of `--fuzz`'s first case (`--fuzz 1 --fuzz-start K` replays case K).
    #[arg(long, default_value_t = 0)]
    pub fuzz_start: usize,
    /// Where `--fuzz` writes each finding's recipe and shell.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds a building of `--sweep`, or a case of `--fuzz`, may take before it counts as
    /// timed out.
    #[arg(long, default_value_t = 120.0)]
    pub timeout: f64,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: BenchArgs) -> Result<(), Failure> {
    let print = |r: &serde_json::Value, human: fn(&serde_json::Value) -> String| match a.json {
        true => print_out(&(serde_json::to_string_pretty(r).unwrap_or_default() + "\n")),
        false => print_out(&human(r)),
    };
    if let Some(paths) = &a.sweep {
        let inputs = if paths.is_empty() { super::sweep::default_inputs() } else { paths.clone() };
        let sweep = super::sweep::Sweep {
            inputs,
            styles: a.sweep_styles,
            levels: a.levels.clone(),
            sample: a.sweep_sample,
            jobs: a.jobs,
            timeout_s: a.timeout,
            model: a.model.clone(),
        };
        let r = super::sweep::run(&sweep)?;
        print(&r, super::sweep::human)?;
        let bad = r["panics"].as_u64().unwrap_or(0) + r["timed_out"].as_u64().unwrap_or(0);
        return match bad {
            0 => Ok(()),
            n => Err(Failure { code: 1, error: anyhow::anyhow!("{n} buildings panicked or timed out") }),
        };
    }
    if let Some(builds) = a.fuzz {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let soak = super::soak::Soak {
            builds,
            start: a.fuzz_start,
            seed: a.seed,
            jobs: a.jobs.unwrap_or(cores),
            timeout_s: a.timeout,
            out: a.out.clone(),
            model: a.model.clone(),
        };
        let r = super::soak::run(&soak)?;
        print(&r, super::soak::human)?;
        let findings = r["findings"].as_array().map_or(0, |f| f.len());
        return match findings {
            0 => Ok(()),
            n => Err(Failure { code: 1, error: anyhow::anyhow!("{n} findings") }),
        };
    }
    if let Some(mb) = a.citygml {
        let r = citygml_bench(mb).map_err(|e| Failure { code: 1, error: e })?;
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        let text = format!(
            "CityGML reader on a generated file of {:.0} MB ({} buildings)\n\
             one building (--object), streamed: {:6.2} s  {:6.1} MB/s  peak RSS {:6.1} MB\n\
             every building, streamed:          {:6.2} s  {:6.1} MB/s  peak RSS {:6.1} MB\n\
             every building, file in memory:    {:6.2} s  {:6.1} MB/s  peak RSS {:6.1} MB (the file read whole first, as the other formats are)\n",
            r["file_mb"].as_f64().unwrap_or(0.0),
            r["buildings"],
            r["one"]["seconds"].as_f64().unwrap_or(0.0),
            r["one"]["mb_per_s"].as_f64().unwrap_or(0.0),
            r["one"]["peak_rss_mb"].as_f64().unwrap_or(0.0),
            r["all"]["seconds"].as_f64().unwrap_or(0.0),
            r["all"]["mb_per_s"].as_f64().unwrap_or(0.0),
            r["all"]["peak_rss_mb"].as_f64().unwrap_or(0.0),
            r["in_memory"]["seconds"].as_f64().unwrap_or(0.0),
            r["in_memory"]["mb_per_s"].as_f64().unwrap_or(0.0),
            r["in_memory"]["peak_rss_mb"].as_f64().unwrap_or(0.0),
        );
        return print_out(&text);
    }
    if a.lsp {
        let exe = std::env::current_exe().map_err(|e| Failure { code: 1, error: e.into() })?;
        let recipes = if a.recipe.is_empty() {
            // The large block reads the shared fixtures beside the clone; left out without them.
            let block = PathBuf::from("examples/zurich_block.proxy");
            let mut r = vec![PathBuf::from("examples/timber_house.proxy"), PathBuf::from("examples/round_tower.proxy")];
            if std::path::Path::new("../shared/data/cityjson/zurich_subset_lod2.city.json").is_file() {
                r.push(block);
            }
            r
        } else {
            a.recipe.clone()
        };
        let r = proxybuild::lsp::bench::run(&exe, &recipes, a.reps.clamped(1, 50), a.pins.max(1))
            .map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })?;
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        return print_out(&r.human());
    }
    if let Some(tiles) = &a.batch {
        let r = batch_bench(&a, tiles)?;
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        return print_out(&batch_human(&r));
    }
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    if a.build {
        let params = proxybuild::params::ParamTable::shipped();
        let lib =
            proxybuild::library::Library::shipped(&roles, &params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let book =
            proxybuild::attrs::rules::RuleBook::shipped(&params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let r = proxybuild::instantiate::bench::run(
            &model,
            &roles,
            &params,
            &lib,
            &book,
            proxybuild::instantiate::bench::Workload {
                buildings: a.buildings.unwrap_or(100),
                target_slots: a.slots,
                reps: a.reps.max(3),
            },
        );
        let recipe = std::path::Path::new("examples/timber_house.proxy");
        let example = match recipe.is_file() {
            true => Some(example_levels(recipe, &a.model, a.reps.clamped(3, 20))?),
            false => None,
        };
        if a.json {
            let j = serde_json::json!({ "generated": r, "timber_house": example });
            return print_out(&(serde_json::to_string_pretty(&j).unwrap_or_default() + "\n"));
        }
        let mut text = r.human();
        if let Some(levels) = example {
            text += &format!(
                "{} through the engine (shell read, proxy, build, GLB with textures; a fresh engine each run, the\n  process's first run bakes the texture maps):\n",
                recipe.display()
            );
            for l in levels {
                text += &format!(
                    "  {:<6} {:>7} triangles  {:>5.2} MB  first run {:>8.3} ms, then median {:>8.3} ms\n",
                    l.detail.name(),
                    l.triangles,
                    l.bytes as f64 / 1e6,
                    l.first_ms,
                    l.median_ms
                );
            }
        }
        return print_out(&text);
    }
    let report = proxybuild::proxy::bench::run(&model, &roles, [a.faces, a.edges], a.reps.max(3));
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    print_out(&report.human())
}

/// Peak resident memory of this process since the last reset, in MB (Linux; 0 elsewhere).
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .map_or(0.0, |kb: f64| kb / 1024.0)
}

/// Reset the peak to the current resident memory (Linux `clear_refs` 5).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Write a CityGML 2.0 city of about `mb` megabytes (10 × 8 × 6 m LoD2 boxes on a grid, walls,
/// roof and ground as thematic surfaces under a `lod2Solid` of references) and time the reader.
fn citygml_bench(mb: u64) -> anyhow::Result<serde_json::Value> {
    use std::io::Write as _;
    use std::time::Instant;
    let dir = TempDir(std::env::temp_dir().join(format!("proxybuild-bench-citygml-{}", std::process::id())));
    std::fs::create_dir_all(&dir.0)?;
    let path = dir.0.join("city.gml");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path)?);
    writeln!(
        out,
        r#"<?xml version="1.0" encoding="UTF-8"?>
<core:CityModel xmlns:core="http://www.opengis.net/citygml/2.0" xmlns:bldg="http://www.opengis.net/citygml/building/2.0" xmlns:gml="http://www.opengis.net/gml" xmlns:xlink="http://www.w3.org/1999/xlink">"#
    )?;
    let target = mb.max(1) * 1_000_000;
    let mut written = 0u64;
    let mut n = 0usize;
    while written < target {
        let (x0, y0) = ((n % 1000) as f64 * 20.0, (n / 1000) as f64 * 20.0);
        let p = |x: f64, y: f64, z: f64| format!("{:.3} {:.3} {z:.3}", 85000.0 + x0 + x, 446000.0 + y0 + y);
        let c = [(0.0, 0.0), (10.0, 0.0), (10.0, 8.0), (0.0, 8.0)];
        let mut faces: Vec<(&str, Vec<String>)> = Vec::new();
        faces.push(("GroundSurface", c.iter().rev().map(|&(x, y)| p(x, y, 0.0)).collect()));
        faces.push(("RoofSurface", c.iter().map(|&(x, y)| p(x, y, 6.0)).collect()));
        for k in 0..4 {
            let ((ax, ay), (bx, by)) = (c[k], c[(k + 1) % 4]);
            faces.push(("WallSurface", vec![p(ax, ay, 0.0), p(bx, by, 0.0), p(bx, by, 6.0), p(ax, ay, 6.0)]));
        }
        let mut b = format!(
            "<core:cityObjectMember><bldg:Building gml:id=\"b{n}\"><bldg:lod2Solid><gml:Solid><gml:exterior><gml:CompositeSurface>"
        );
        for k in 0..faces.len() {
            b += &format!("<gml:surfaceMember xlink:href=\"#b{n}p{k}\"/>");
        }
        b += "</gml:CompositeSurface></gml:exterior></gml:Solid></bldg:lod2Solid>\n";
        for (k, (label, ring)) in faces.iter().enumerate() {
            b += &format!(
                "<bldg:boundedBy><bldg:{label}><bldg:lod2MultiSurface><gml:MultiSurface><gml:surfaceMember><gml:Polygon gml:id=\"b{n}p{k}\"><gml:exterior><gml:LinearRing><gml:posList srsDimension=\"3\">{} {}</gml:posList></gml:LinearRing></gml:exterior></gml:Polygon></gml:surfaceMember></gml:MultiSurface></bldg:lod2MultiSurface></bldg:{label}></bldg:boundedBy>\n",
                ring.join(" "),
                ring[0]
            );
        }
        b += "</bldg:Building></core:cityObjectMember>\n";
        out.write_all(b.as_bytes())?;
        written += b.len() as u64;
        n += 1;
    }
    writeln!(out, "</core:CityModel>")?;
    out.flush()?;
    drop(out);
    let size = std::fs::metadata(&path)?.len() as f64 / 1e6;
    let phase = |opts: proxybuild::shell::LoadOptions, in_memory: bool| -> anyhow::Result<serde_json::Value> {
        reset_peak();
        let t = Instant::now();
        let shells = if in_memory {
            let bytes = std::fs::read(&path)?;
            proxybuild::shell::citygml::parse(&path, &bytes, &opts)?
        } else {
            proxybuild::shell::read_raw(&path, &opts)?
        };
        let secs = t.elapsed().as_secs_f64();
        let faces: usize = shells.iter().map(|s| s.faces.len()).sum();
        let r = serde_json::json!({"seconds": secs, "mb_per_s": size / secs.max(1e-9), "peak_rss_mb": peak_rss_mb(), "shells": shells.len(), "faces": faces});
        drop(shells);
        Ok(r)
    };
    let one = proxybuild::shell::LoadOptions { object: Some(format!("b{}", n - 1)), ..Default::default() };
    let one = phase(one, false)?;
    let all = phase(Default::default(), false)?;
    let in_memory = phase(Default::default(), true)?;
    Ok(serde_json::json!({"file_mb": size, "buildings": n, "one": one, "all": all, "in_memory": in_memory}))
}

/// A folder removed when dropped.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Bytes of the files in `dir` whose names end with `ext`.
fn bytes_of(dir: &std::path::Path, ext: &str) -> u64 {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(ext))
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

/// `batch` over `tiles` (or a generated tile), `--reps` times (at most 3) on `--jobs` threads and
/// on one, GLB and CityJSON written: buildings/s, the ratio, stage times, output sizes.
fn batch_bench(a: &BenchArgs, tiles: &[PathBuf]) -> Result<serde_json::Value, Failure> {
    use super::batch::{BatchArgs, OutFormat, execute};
    let fail = |e: std::io::Error| Failure { code: 1, error: e.into() };
    let dir = TempDir(std::env::temp_dir().join(format!("proxybuild-bench-batch-{}", std::process::id())));
    std::fs::create_dir_all(&dir.0).map_err(fail)?;
    let (inputs, tile) = if tiles.is_empty() {
        let n = a.buildings.unwrap_or(900);
        let path = dir.0.join("tile.city.jsonl");
        std::fs::write(&path, proxybuild::dataset::tile::stream(n, 1)).map_err(fail)?;
        (vec![path], format!("generated 3D BAG-like LoD 2.2 tile, {n} buildings (seed 1)"))
    } else {
        (tiles.to_vec(), tiles.iter().map(|t| t.display().to_string()).collect::<Vec<_>>().join(", "))
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = a.jobs.unwrap_or(cores).max(1);
    let reps = a.reps.clamped(1, 3);
    let out = dir.0.join("out");
    let mut runs = serde_json::Map::new();
    let mut configs = vec![jobs];
    if jobs > 1 {
        configs.push(1);
    }
    for &j in &configs {
        let mut secs = Vec::new();
        let mut last = None;
        for _ in 0..reps {
            let _ = std::fs::remove_dir_all(&out);
            reset_peak();
            let args = BatchArgs {
                inputs: inputs.clone(),
                out: out.clone(),
                style: Some("a dutch brick house, classical, with slate roof".into()),
                recipe: None,
                style_by: None,
                jobs: Some(j),
                resume: false,
                retry_failed: false,
                building_timeout: 120.0,
                assets: None,
                styles: None,
                lod: None,
                format: vec![OutFormat::Glb, OutFormat::Cityjson],
                textures: false,
                detail: Default::default(),
                model: a.model.clone(),
                json: false,
            };
            let o = execute(&args)?;
            secs.push(o.seconds);
            last = Some(o);
        }
        let Some(o) = last else { continue };
        let s = &o.summary;
        let built = s.ok.max(1) as f64;
        let stages: serde_json::Map<String, serde_json::Value> = s
            .stage_ms
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!((v / built * 1000.0).round() / 1000.0)))
            .collect();
        let med = proxybuild::proxy::bench::median(secs.clone());
        runs.insert(
            format!("jobs_{j}"),
            serde_json::json!({
                "jobs": j,
                "seconds": secs,
                "median_s": med,
                "buildings_per_s": s.total as f64 / med.max(1e-9),
                "buildings": s.total, "ok": s.ok, "failed": s.failed,
                "stage_ms_per_building": stages,
                "glb_mb": bytes_of(&out, ".glb") as f64 / 1e6,
                "cityjson_mb": bytes_of(&out, ".city.jsonl") as f64 / 1e6 + bytes_of(&out, ".city.json") as f64 / 1e6,
                "peak_rss_mb": peak_rss_mb(),
            }),
        );
    }
    let rate = |k: &str| runs.get(k).and_then(|r| r["buildings_per_s"].as_f64()).unwrap_or(0.0);
    let speedup = if jobs > 1 { rate(&format!("jobs_{jobs}")) / rate("jobs_1").max(1e-9) } else { 1.0 };
    Ok(
        serde_json::json!({"tile": tile, "cores": cores, "reps": reps, "format": "glb,cityjson", "runs": runs, "speedup": speedup}),
    )
}

fn batch_human(r: &serde_json::Value) -> String {
    let mut out = format!(
        "batch on {} (GLB and CityJSON written), median of {} run(s):\n",
        r["tile"].as_str().unwrap_or(""),
        r["reps"]
    );
    if let Some(runs) = r["runs"].as_object() {
        for run in runs.values() {
            out += &format!(
                "  --jobs {}: {} buildings ({} ok, {} failed) in {:.2} s → {:.1} buildings/s; GLB {:.1} MB, CityJSON {:.1} MB, peak RSS {:.0} MB\n",
                run["jobs"],
                run["buildings"],
                run["ok"],
                run["failed"],
                run["median_s"].as_f64().unwrap_or(0.0),
                run["buildings_per_s"].as_f64().unwrap_or(0.0),
                run["glb_mb"].as_f64().unwrap_or(0.0),
                run["cityjson_mb"].as_f64().unwrap_or(0.0),
                run["peak_rss_mb"].as_f64().unwrap_or(0.0),
            );
            if let Some(st) = run["stage_ms_per_building"].as_object() {
                let parts: Vec<String> =
                    st.iter().map(|(k, v)| format!("{k} {:.2}", v.as_f64().unwrap_or(0.0))).collect();
                out += &format!("    ms per building (summed over threads): {}\n", parts.join(", "));
            }
        }
    }
    out += &format!("  speedup over one thread: {:.2}×\n", r["speedup"].as_f64().unwrap_or(0.0));
    out
}

/// One level of detail of a recipe, built end to end by a fresh engine each run.
#[derive(serde::Serialize)]
struct ExampleLevel {
    detail: proxybuild::instantiate::Detail,
    triangles: usize,
    bytes: usize,
    /// The first run of the process, which bakes the texture maps.
    first_ms: f64,
    /// The median of the later runs (maps cached, as in the language server and `watch`).
    median_ms: f64,
}

/// `recipe` at each level, `reps` runs each after the first, levels alternating: compute (shell
/// read, proxy, attributes, build) and the GLB's assembly, on a fresh engine every time so
/// nothing of an earlier build is reused.
fn example_levels(
    recipe: &std::path::Path,
    model: &super::ModelArgs,
    reps: usize,
) -> Result<Vec<ExampleLevel>, Failure> {
    use proxybuild::instantiate::Detail;
    let text = std::fs::read_to_string(recipe)
        .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: {e}", recipe.display()) })?;
    let mut out: Vec<ExampleLevel> = Vec::new();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); 3];
    for rep in 0..=reps {
        for (k, detail) in Detail::ALL.into_iter().enumerate() {
            let settings = proxybuild::engine::Settings { detail: Some(detail), ..Default::default() };
            let mut engine = super::engine(None, None, model, settings)?;
            let t = std::time::Instant::now();
            let mut o = engine.compute(recipe, &text);
            engine.assemble(&mut o);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let Some(b) = o.building.as_ref() else {
                return Err(Failure { code: 1, error: anyhow::anyhow!("{}: nothing was built", recipe.display()) });
            };
            if rep == 0 {
                out.push(ExampleLevel {
                    detail,
                    triangles: b.triangle_count(),
                    bytes: o.glb.as_ref().map_or(0, |g| g.len()),
                    first_ms: ms,
                    median_ms: 0.0,
                });
            } else {
                times[k].push(ms);
            }
        }
    }
    for (l, t) in out.iter_mut().zip(times) {
        l.median_ms = proxybuild::proxy::bench::median(t);
    }
    Ok(out)
}
