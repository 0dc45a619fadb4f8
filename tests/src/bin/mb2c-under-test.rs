//! The `mb2c` command line, built inside the end-to-end test package (see Cargo.toml).
fn main() {
    std::process::exit(mb2c::cli::main());
}
