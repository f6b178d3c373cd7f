//! The `firmware-sim` command line: list the plants, inspect a policy file, run one in
//! the loop.

use clap::{Parser, Subcommand};
use firmware_sim::sil;
use std::process::ExitCode;
use taac_infer::Policy;
use taac_infer::format::Floats as _;

#[derive(Parser)]
#[command(
    name = "firmware-sim",
    version,
    about = "Run taac policies in the loop, as firmware would"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in plants.
    Plants {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Show a policy file's header, dimensions, sizes and checksum.
    Inspect {
        #[command(flatten)]
        policy: firmware_sim::cli::PolicyPath,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write a policy file as a C header (`const uint8_t NAME[]`, `NAME_LEN`), for firmware
    /// with no file system.
    CArray {
        #[command(flatten)]
        policy: firmware_sim::cli::PolicyPath,
        /// The header to write.
        #[arg(long)]
        out: std::path::PathBuf,
        /// The array's C identifier.
        #[arg(long, default_value = "taac_policy")]
        name: String,
    },
    /// Run a policy in closed loop on a plant, with optional sensor, actuator and fault models.
    Run {
        #[command(flatten)]
        policy: firmware_sim::cli::PolicyPath,
        /// The plant.
        #[arg(long)]
        plant: String,
        /// Episodes.
        #[arg(long, allow_negative_numbers = true, default_value_t = 10)]
        episodes: usize,
        /// Reset seed of the first episode (episode i uses it + i); the default is the
        /// one every command evaluates on, disjoint from training's.
        #[arg(long = "episode-seed", alias = "seed", value_name = "SEED", allow_negative_numbers = true, default_value_t = firmware_sim::FIRST_EVAL_SEED)]
        seed: u64,
        /// Sample actions and switches as in rollout (from a generator seeded with --episode-seed)
        /// instead of taking the mode; in this process only, not with --pil.
        #[arg(long)]
        sampled: bool,
        #[command(flatten)]
        conditions: ConditionArgs,
        /// Write each episode's trace into this directory: episode-NNN.csv (every tick) and
        /// episode-NNN.png (observations, actions, b and the critic's values).
        #[arg(long, value_name = "DIR")]
        trace: Option<std::path::PathBuf>,
        /// Processor in the loop: make every decision on the firmware build (firmware-m4's
        /// `pil` binary) running in qemu-system-arm, and report its instructions.
        #[arg(long, value_name = "ELF")]
        pil: Option<std::path::PathBuf>,
        #[command(flatten)]
        real_time: RealTimeArgs,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// How `run --pil` measures its decisions against the control period.
#[derive(clap::Args)]
struct RealTimeArgs {
    /// The part's core clock, for the share of the control period a decision takes at
    /// one instruction per cycle (with --pil; the default is an nRF52840's 64 MHz).
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 64e6,
        allow_negative_numbers = true
    )]
    clock_hz: f64,
    /// The control period in seconds (with --pil); the default is the policy file's own.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    period: Option<f64>,
    /// Fail (exit 1, naming the episode and tick) if any decision takes longer than
    /// the period at --clock-hz (with --pil).
    #[arg(long)]
    deadline: bool,
}

/// Sensor, actuator and fault options of `run`; all off by default.
#[derive(clap::Args)]
struct ConditionArgs {
    /// Quantise readings to this many bits over [-sensor-range, sensor-range].
    #[arg(long, allow_negative_numbers = true)]
    sensor_bits: Option<u32>,
    /// Range of the quantiser.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    sensor_range: f32,
    /// Standard deviation of Gaussian sensor noise.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    sensor_noise: f32,
    /// Constant sensor bias.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    sensor_bias: f32,
    /// New readings every this many ticks.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    sample_hold: u32,
    /// Saturate the delivered command at this magnitude (network units, 1 = full range).
    #[arg(long, allow_negative_numbers = true)]
    act_saturation: Option<f32>,
    /// Largest change of the delivered command per tick (network units).
    #[arg(long, allow_negative_numbers = true)]
    act_rate: Option<f32>,
    /// Ticks between a command and its delivery.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    act_delay: usize,
    /// A fault KIND:START:END[:VALUE] (dropout, nan, inf, range, stuck, authority); repeatable.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<String>,
    /// Seed of the sensor noise.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    noise_seed: u64,
}

impl ConditionArgs {
    fn build(&self) -> Result<firmware_sim::conditions::Conditions, String> {
        let faults = self
            .faults
            .iter()
            .map(|f| firmware_sim::conditions::Fault::parse(f))
            .collect::<Result<_, _>>()?;
        // used only with --sensor-bits, and checked without it too: a bad value given
        // is a mistake either way
        if !(self.sensor_range.is_finite() && self.sensor_range > 0.0) {
            return Err(format!(
                "--sensor-range must be positive and finite, not {}",
                self.sensor_range
            ));
        }
        let conditions = firmware_sim::conditions::Conditions {
            quantize: self.sensor_bits.map(|b| (b, self.sensor_range)),
            noise: self.sensor_noise,
            bias: self.sensor_bias,
            hold: self.sample_hold,
            saturation: self.act_saturation,
            rate_limit: self.act_rate,
            delay: self.act_delay,
            faults,
            seed: self.noise_seed,
        };
        conditions.validate()?;
        Ok(conditions)
    }
}

fn bad_input(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(2)
}

/// What to do about a file of an older format version.
fn hint(e: &taac_infer::FormatError) -> &'static str {
    match e {
        taac_infer::FormatError::UnsupportedVersion { found }
            if *found < taac_infer::format::FORMAT_VERSION =>
        {
            "; re-export the run with this version: taac-train export --run DIR --out FILE"
        }
        _ => "",
    }
}

/// The policy file at `path`, read no further than its header allows; a header or
/// size that is not a policy's is said as the decoder would say it.
fn read(path: &std::path::Path) -> Result<Vec<u8>, String> {
    use firmware_sim::policy_file::{ReadError, read_policy};
    read_policy(path).map_err(|e| match e {
        ReadError::Io { .. } => e.to_string(),
        ReadError::Format(f) => format!("{}: {f}{}", path.display(), hint(&f)),
    })
}

/// Writes the valid policy file `path` as a C header.
fn c_array(path: &std::path::Path, out: &std::path::Path, name: &str) -> ExitCode {
    if !taac_infer::format::is_c_identifier(name) {
        return bad_input(format!("--name '{name}' is not a C identifier"));
    }
    let bytes = match read(path) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    if let Err(e) = Policy::from_bytes(&bytes) {
        return bad_input(format!("{}: {e}{}", path.display(), hint(&e)));
    }
    if let Err(e) = std::fs::write(out, firmware_sim::policy_file::c_array(&bytes, name)) {
        return bad_input(format!("cannot write {}: {e}", out.display()));
    }
    firmware_sim::say!("wrote {} ({name}, {} bytes)", out.display(), bytes.len());
    ExitCode::SUCCESS
}

fn inspect(path: &std::path::Path, json: bool) -> ExitCode {
    let bytes = match read(path) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let policy = match Policy::from_bytes(&bytes) {
        Ok(p) => p,
        Err(e) => return bad_input(format!("{}: {e}{}", path.display(), hint(&e))),
    };
    let m = policy.model();
    let wiring = policy.wiring();
    let known = |t: Option<&str>| t.filter(|t| !t.is_empty()).map(str::to_owned);
    // one entry per channel in the networks' order: its label, and its range where the
    // file records one (a JSON null for an infinite end)
    let channels = |labels: Vec<&str>, range: Option<(Vec<f32>, Vec<f32>)>, n: u16| {
        (0..usize::from(n))
            .map(|i| {
                let mut c = serde_json::json!({ "label": labels.get(i) });
                if let Some((low, high)) = &range {
                    c["low"] = serde_json::json!(low.get(i).filter(|v| v.is_finite()));
                    c["high"] = serde_json::json!(high.get(i).filter(|v| v.is_finite()));
                }
                c
            })
            .collect::<Vec<_>>()
    };
    let observations = channels(
        wiring
            .map(|w| w.observation_labels().collect())
            .unwrap_or_default(),
        wiring.filter(|w| !w.observation_low.is_empty()).map(|w| {
            (
                w.observation_low.iter().collect(),
                w.observation_high.iter().collect(),
            )
        }),
        m.obs_dim,
    );
    let actions = channels(
        wiring
            .map(|w| w.action_labels().collect())
            .unwrap_or_default(),
        Some((
            m.action_low.iter().collect(),
            m.action_high.iter().collect(),
        )),
        m.act_dim,
    );
    let (_, _, hid) = policy.capacities();
    let state = policy.state_bytes();
    let info = serde_json::json!({
        "schema": "taac.inspect/1",
        "file": path.display().to_string(),
        "format_version": policy.version(),
        "bytes": bytes.len(),
        "crc32": format!("{:#010x}", policy.crc32()),
        "weights": policy.weights().name(),
        "plant": known(wiring.map(|w| w.plant)),
        "method": known(wiring.map(|w| w.method)),
        "control_period_s": wiring.map(|w| w.control_period).filter(|p| *p > 0.0),
        "observations": observations,
        "actions": actions,
        "obs_dim": m.obs_dim,
        "act_dim": m.act_dim,
        "hidden": m.hidden.iter().collect::<Vec<_>>(),
        "activation": format!("{:?}", m.activation),
        "critic_replicas": m.critics().count(),
        "parameters": policy.parameter_count(),
        "obs_norm": m.obs_norm.is_some(),
        "action_low": m.action_low.iter().collect::<Vec<_>>(),
        "action_high": m.action_high.iter().collect::<Vec<_>>(),
        "switch_alpha": m.switch_alpha,
        "advantage_clip": m.advantage_clip,
        "switching": m.switching.to_string(),
        "decider_capacities": { "obs": m.obs_dim, "act": m.act_dim, "hidden": hid },
        "decision_state_bytes": state,
    });
    if json {
        firmware_sim::say!("{info}");
    } else {
        firmware_sim::say!("{}", summary(&info));
    }
    ExitCode::SUCCESS
}

/// `inspect`'s JSON as a person reads it: what the file is, what it was trained on, how
/// to wire it (each channel in the networks' order) and what a firmware must reserve.
fn summary(info: &serde_json::Value) -> String {
    use std::fmt::Write as _;
    let text = |k: &str| match &info[k] {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => "not recorded".into(),
        v => v.to_string(),
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: policy format version {}, {} bytes, crc32 {}",
        text("file"),
        text("format_version"),
        text("bytes"),
        text("crc32")
    );
    let period = info["control_period_s"]
        .as_f64()
        .map_or("not recorded".into(), |p| format!("{} s", p as f32));
    let _ = writeln!(
        out,
        "plant {}, method {}, control period {period}",
        text("plant"),
        text("method")
    );
    let hidden: Vec<String> = info["hidden"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|h| h.to_string())
        .collect();
    let _ = writeln!(
        out,
        "networks: {} weights, hidden ({}) {}, {} critic replica(s), {} parameters, switch rule {}",
        text("weights"),
        hidden.join(", "),
        text("activation").to_lowercase(),
        text("critic_replicas"),
        text("parameters"),
        text("switching")
    );
    for (side, key) in [("observations", "observations"), ("actions", "actions")] {
        let channels = info[key].as_array().cloned().unwrap_or_default();
        let _ = writeln!(out, "{side} ({}), in the networks' order:", channels.len());
        for (i, c) in channels.iter().enumerate() {
            let end = |k: &str, inf: &str| {
                c[k].as_f64()
                    .map_or(inf.into(), |v| format!("{}", v as f32))
            };
            let label = c["label"].as_str().unwrap_or("(no label)");
            let range = if c.get("low").is_some() {
                format!("[{}, {}]", end("low", "-inf"), end("high", "inf"))
            } else {
                "(range not recorded)".into()
            };
            let _ = writeln!(out, "  {i:>2}  {label:<44} {range}");
        }
    }
    let caps = &info["decider_capacities"];
    let _ = write!(
        out,
        "a decider needs capacities OBS >= {}, ACT >= {}, HID >= {} (Decider<'_, {}, {}, {}>: {} bytes of decision state)",
        caps["obs"],
        caps["act"],
        caps["hidden"],
        caps["obs"],
        caps["act"],
        caps["hidden"],
        text("decision_state_bytes")
    );
    // what a firmware declares for it, bound in place (no copy on the stack), and the
    // PIL build's capacities for it
    let _ = write!(
        out,
        "\nin a firmware: static mut DECIDER: Decider<'static, {}, {}, {}> = Decider::unbound(); \
         then DECIDER.bind(POLICY, seed) (PIL build: TAAC_PIL_CAPACITIES={},{},{})",
        caps["obs"], caps["act"], caps["hidden"], caps["obs"], caps["act"], caps["hidden"],
    );
    out
}

/// Where `run` writes traces, and the files it wrote.
fn write_traces(
    dir: &std::path::Path,
    traces: &[firmware_sim::trace::Trace],
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for (i, trace) in traces.iter().enumerate() {
        let csv = dir.join(format!("episode-{i:03}.csv"));
        std::fs::write(&csv, trace.to_csv())
            .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
        trace
            .plot(&dir.join(format!("episode-{i:03}.png")))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

struct RunArgs<'a> {
    policy: &'a std::path::Path,
    plant: &'a str,
    episodes: usize,
    seed: u64,
    sampled: bool,
    conditions: &'a ConditionArgs,
    trace: Option<&'a std::path::Path>,
    pil: Option<&'a std::path::Path>,
    real_time: &'a RealTimeArgs,
    json: bool,
}

fn run(args: &RunArgs<'_>) -> ExitCode {
    use firmware_sim::pil::RealTime;
    let RunArgs {
        policy,
        plant,
        episodes,
        seed,
        ..
    } = *args;
    if episodes == 0 {
        return bad_input("--episodes must be at least 1");
    }
    if args.sampled && args.pil.is_some() {
        return bad_input(
            "--sampled decides on the host; the firmware build under --pil decides greedily",
        );
    }
    let mode = if args.sampled {
        taac_infer::Mode::Sampled
    } else {
        taac_infer::Mode::Greedy
    };
    let rt = args.real_time;
    if args.pil.is_none() && (rt.deadline || rt.period.is_some()) {
        return bad_input(
            "--deadline and --period measure the target's decisions: they need --pil",
        );
    }
    if !(rt.clock_hz.is_finite() && rt.clock_hz > 0.0) {
        return bad_input(format!(
            "--clock-hz must be positive and finite, not {}",
            rt.clock_hz
        ));
    }
    if let Some(p) = rt.period
        && !(p.is_finite() && p > 0.0)
    {
        return bad_input(format!("--period must be positive and finite, not {p}"));
    }
    let conditions = match args.conditions.build() {
        Ok(c) => c,
        Err(e) => return bad_input(e),
    };
    let bytes = match read(policy) {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    // the period: --period, else the file's own (0 when it does not know it)
    let period = rt.period.or_else(|| {
        taac_infer::Policy::from_bytes(&bytes)
            .ok()
            .and_then(|p| p.wiring().map(|w| w.control_period))
            // the f32's shortest decimal, so 0.05 reads as 0.05, not 0.0500000007
            .and_then(|p| p.to_string().parse::<f64>().ok())
            .filter(|&p| p > 0.0)
    });
    if args.pil.is_some() && rt.deadline && period.is_none() {
        return bad_input(format!(
            "--deadline: {} does not say its control period; give it with --period SECONDS",
            policy.display()
        ));
    }
    let mut env = match firmware_sim::make(plant) {
        Ok(e) => e,
        Err(e) => return bad_input(e),
    };
    let mut target = None;
    let result = match args.pil {
        Some(elf) => firmware_sim::pil::Target::start(elf, &bytes, seed).and_then(|t| {
            let t = target.insert(t);
            let mut traces = Vec::new();
            let keep = args.trace.map(|_| &mut traces);
            let report =
                sil::closed_loop_with(&bytes, env.as_mut(), episodes, seed, &conditions, t, keep)?;
            Ok((report, traces))
        }),
        None => {
            let mut traces = Vec::new();
            let keep = args.trace.map(|_| &mut traces);
            sil::run_in_mode(
                &bytes,
                env.as_mut(),
                episodes,
                seed,
                &conditions,
                mode,
                keep,
            )
            .map(|r| (r, traces))
        }
    };
    let instructions = target
        .as_ref()
        .map(firmware_sim::pil::Target::instructions_per_decision);
    let stack = target.as_mut().and_then(|t| t.stack_bytes().ok());
    let timings = target.as_ref().map_or(&[][..], |t| t.timings.as_slice());
    let max_instructions = timings.iter().map(|t| t.instructions).max();
    let real_time = period.and_then(|p| RealTime::of(timings, rt.clock_hz, p));
    let (report, traces) = match result {
        Ok(r) => r,
        Err(e @ sil::SilError::Env(_)) => {
            eprintln!("error: {plant}: {e}");
            return ExitCode::FAILURE;
        }
        // the target, not the plant, failed: name the firmware
        Err(e @ sil::SilError::Target(_)) => {
            let elf = args
                .pil
                .map_or_else(String::new, |p| p.display().to_string());
            eprintln!("error: the target {elf}: {e}");
            return ExitCode::FAILURE;
        }
        Err(sil::SilError::Format(e)) => {
            return bad_input(format!(
                "{}: bad policy file: {e}{}",
                policy.display(),
                hint(&e)
            ));
        }
        Err(e) => return bad_input(format!("{}: {e}", policy.display())),
    };
    if let Some(dir) = args.trace
        && let Err(e) = write_traces(dir, &traces)
    {
        return bad_input(e);
    }
    if args.json {
        firmware_sim::say!(
            "{}",
            serde_json::json!({
                "schema": "taac.run/1",
                "plant": plant, "episodes": episodes, "seed": seed,
                "mode": if args.sampled { "sampled" } else { "greedy" },
                "conditions": conditions.to_string(),
                "mean_return": report.mean_return(), "returns": report.returns, "steps": report.steps,
                "success_rate": report.success_rate(), "successes": report.successes,
                "success_criterion": report.success_criterion,
                "repeat_ratio": report.repeat_ratio, "switches_per_second": report.switches_per_second,
                "fallbacks": report.fallbacks, "ns_per_decision": report.ns_per_decision,
                "multiply_adds_per_decision": report.multiply_adds_per_decision,
                "flash_bytes": report.flash_bytes, "activation_bytes": report.activation_bytes,
                "trace_dir": args.trace.map(|d| d.display().to_string()),
                "target_instructions_per_decision": instructions,
                "target_instructions_max": max_instructions,
                "target_stack_bytes": stack,
                "clock_hz": args.pil.map(|_| rt.clock_hz),
                "period_s": args.pil.and(period),
                "period_share_mean": real_time.map(|r| r.shares().0),
                "period_share_max": real_time.map(|r| r.shares().1),
            })
        );
    } else {
        let mode = if args.sampled { "sampled" } else { "greedy" };
        firmware_sim::say!(
            "plant              {plant}, {episodes} {mode} episodes from seed {seed}"
        );
        firmware_sim::say!("conditions         {conditions}");
        firmware_sim::say!("mean return        {:.3}", report.mean_return());
        firmware_sim::say!(
            "success rate       {:.3} ({})",
            report.success_rate(),
            report.success_criterion
        );
        firmware_sim::say!("repeat ratio       {:.3}", report.repeat_ratio);
        firmware_sim::say!("switches/s         {:.2}", report.switches_per_second);
        firmware_sim::say!("fallbacks          {}", report.fallbacks);
        firmware_sim::say!(
            "multiply-adds      {} per decision",
            report.multiply_adds_per_decision
        );
        match instructions {
            Some(i) => {
                firmware_sim::say!(
                    "instructions       {i:.0} per decision on the target, at most {} (QEMU -icount, +-{})",
                    max_instructions.unwrap_or(0),
                    firmware_sim::pil::INSTRUCTIONS_PER_COUNT
                );
                match (real_time, period) {
                    (Some(r), Some(p)) => {
                        let (mean, max) = r.shares();
                        firmware_sim::say!(
                            "real time          {:.1} % of the {:.1} ms period at {:.0} MHz, at most {:.1} % (at one instruction per cycle: a lower bound on the time)",
                            100.0 * mean,
                            1e3 * p,
                            rt.clock_hz / 1e6,
                            100.0 * max
                        );
                    }
                    _ => firmware_sim::say!(
                        "real time          the file does not say its control period: give --period SECONDS"
                    ),
                }
                if let Some(s) = stack {
                    firmware_sim::say!("stack              {s} bytes at most on the target");
                }
            }
            None => firmware_sim::say!("ns per decision    {:.0} (host)", report.ns_per_decision),
        }
        firmware_sim::say!("flash bytes        {}", report.flash_bytes);
        firmware_sim::say!("activation bytes   {}", report.activation_bytes);
        if let Some(dir) = args.trace {
            firmware_sim::say!(
                "traces             {}/episode-NNN.{{csv,png}}",
                dir.display()
            );
        }
    }
    if rt.deadline
        && let Some(r) = real_time
        && let Some(late) = RealTime::first_overrun(timings, r.budget)
    {
        eprintln!(
            "error: the decision at episode {} tick {} took {} instructions, {:.2} ms at {:.0} MHz: over the {:.2} ms period (--deadline)",
            late.episode,
            late.tick,
            late.instructions,
            1e3 * late.instructions as f64 / rt.clock_hz,
            rt.clock_hz / 1e6,
            1e3 * r.budget / rt.clock_hz
        );
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let cli: Cli = match firmware_sim::cli::parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match cli.command {
        Command::Plants { json } => {
            let mut plants: Vec<(&str, String)> = firmware_sim::list()
                .into_iter()
                .map(|(n, d)| (n, d.to_string()))
                .collect();
            let bridge = match firmware_sim::bridge::check() {
                Ok(versions) => format!("bridge ready: {versions}"),
                Err(e) => format!("bridge not ready: {e}"),
            };
            plants.push((
                "gym:ID",
                format!("any Gymnasium environment with a box action space, through a Python child process ({bridge})"),
            ));
            if json {
                let list: Vec<_> = plants
                    .iter()
                    .map(|(n, d)| {
                        let mut entry = serde_json::json!({"name": n, "description": d});
                        // a built-in plant's interface, as a firmware wires it
                        if let Ok(env) = firmware_sim::make(n) {
                            let spec = env.spec();
                            let finite = |v: &[f32]| -> Vec<Option<f32>> {
                                v.iter().map(|x| x.is_finite().then_some(*x)).collect()
                            };
                            entry["obs_dim"] = spec.obs_dim.into();
                            entry["act_dim"] = spec.act_dim().into();
                            entry["obs_labels"] = spec.obs_labels.into();
                            entry["obs_low"] = finite(&spec.obs_low).into();
                            entry["obs_high"] = finite(&spec.obs_high).into();
                            entry["action_labels"] = spec.action_labels.into();
                            entry["action_low"] = spec.action_low.clone().into();
                            entry["action_high"] = spec.action_high.clone().into();
                            entry["dt"] = spec.dt.into();
                            entry["max_steps"] = spec.max_steps.into();
                            entry["success"] = spec.success.to_string().into();
                            entry["reward_threshold"] = spec.reward_threshold.into();
                        }
                        entry
                    })
                    .collect();
                firmware_sim::say!(
                    "{}",
                    serde_json::json!({"schema": "taac.plants/1", "plants": list})
                );
            } else {
                for (name, description) in plants {
                    firmware_sim::say!("{name:28} {description}");
                }
            }
            ExitCode::SUCCESS
        }
        Command::Inspect { policy, json } => inspect(policy.path(), json),
        Command::CArray { policy, out, name } => c_array(policy.path(), &out, &name),
        Command::Run {
            policy,
            plant,
            episodes,
            seed,
            sampled,
            conditions,
            trace,
            pil,
            real_time,
            json,
        } => run(&RunArgs {
            policy: policy.path(),
            plant: &plant,
            episodes,
            seed,
            sampled,
            conditions: &conditions,
            trace: trace.as_deref(),
            pil: pil.as_deref(),
            real_time: &real_time,
            json,
        }),
    }
}
