//! The smallest use of the library: read a mesh, make a verified cage, write it.
//!
//!     cargo run --release --example minimal -- models/homer.off homer.cage.obj

use obbcage::{generate_cage, io, CageParams};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let input = args.next().unwrap_or_else(|| "models/homer.off".into());
    let output = args.next().unwrap_or_else(|| "homer.cage.obj".into());
    let model = io::read_mesh(&input)?;
    // CageParams::default() is this project's best pipeline; CageParams fields tune each stage.
    let cage = generate_cage(&model, &CageParams::default())?;
    io::write_mesh(&output, &cage.mesh)?;
    println!(
        "{}: {} cage vertices",
        output.display(),
        cage.mesh.positions().len()
    );
    Ok(())
}
