//! The `pixtween` binary: a thin shell over [`pixtween::cli`].

fn main() {
    std::process::exit(pixtween::cli::main());
}
