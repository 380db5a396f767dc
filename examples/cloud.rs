//! Makes a point cloud from a mesh: `n` points on its surface, uniform by area, the same for
//! the same seed (`obbcage::sample::surface_points`). The clouds of docs/inputs.md come from it:
//!
//! ```text
//! cargo run --release --example cloud -- models/octopus.off 149671 octopus.xyz [--seed 1]
//! obbcage generate octopus.xyz -o octopus.cloud.obj
//! ```

use obbcage::io::{read_mesh, write_mesh};
use obbcage::sample::surface_points;
use obbcage::Mesh;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: cloud MODEL N OUT.xyz [--seed S]";
    let (model, n, out, seed) = match &args[..] {
        [m, n, o] => (m, n, o, "1"),
        [m, n, o, flag, s] if flag == "--seed" => (m, n, o, s.as_str()),
        _ => {
            eprintln!("{usage}");
            return ExitCode::from(2);
        }
    };
    let (Ok(n), Ok(seed)) = (n.parse::<usize>(), seed.parse::<u64>()) else {
        eprintln!("{usage}: N and S are whole numbers");
        return ExitCode::from(2);
    };
    let result = read_mesh(model.as_ref())
        .map_err(|e| e.to_string())
        .and_then(|mesh| {
            let points = surface_points(&mesh, n, seed);
            Mesh::new(points, Vec::new()).map_err(|e| format!("{model}: {e}"))
        })
        .and_then(|cloud| write_mesh(out.as_ref(), &cloud).map_err(|e| e.to_string()));
    match result {
        Ok(()) => {
            eprintln!("wrote {out}: {n} points from {model}, seed {seed}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("cloud: {e}");
            ExitCode::from(2)
        }
    }
}
