//! The `taac-train` command line.

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use taac_train::bench;

#[derive(Parser)]
#[command(
    name = "taac-train",
    version,
    about = "Train TAAC policies and export them for taac-infer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Time one gradient update beside the bound from its FLOPs and this machine's GEMM speed.
    Bench {
        /// SAC updates to time (the median is reported; TAAC's, 4x larger, a quarter as many).
        #[arg(long, default_value_t = 200)]
        updates: usize,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Bench { updates, json } => {
            if updates == 0 {
                eprintln!("error: --updates must be at least 1");
                return ExitCode::from(2);
            }
            let gemm = bench::gemm_flops_per_second();
            let rows = [
                bench::sac_update(gemm, updates),
                bench::taac_update(gemm, updates),
            ];
            if json {
                let rows: Vec<_> = rows
                    .iter()
                    .map(|r| {
                        serde_json::json!({
                            "name": r.name,
                            "seconds_per_update": r.seconds,
                            "updates_per_second": r.per_second(),
                            "flops": r.flops,
                            "bound_seconds": r.bound_seconds,
                            "efficiency": r.efficiency(),
                        })
                    })
                    .collect();
                println!(
                    "{}",
                    serde_json::json!({"gemm_gflops": gemm / 1e9, "rows": rows})
                );
            } else {
                println!(
                    "GEMM 256x256x256, f32, one thread: {:.1} GFLOP/s\n",
                    gemm / 1e9
                );
                println!(
                    "| work | ms per update | updates/s | GFLOP | bound ms | share of bound |"
                );
                println!("|---|---|---|---|---|---|");
                for r in &rows {
                    println!(
                        "| {} | {:.3} | {:.0} | {:.3} | {:.3} | {:.0}% |",
                        r.name,
                        r.seconds * 1e3,
                        r.per_second(),
                        r.flops / 1e9,
                        r.bound_seconds * 1e3,
                        100.0 * r.efficiency()
                    );
                }
            }
            ExitCode::SUCCESS
        }
    }
}
