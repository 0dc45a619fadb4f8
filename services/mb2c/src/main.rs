fn main() {
    std::process::exit(mb2c::cli::main());
}
