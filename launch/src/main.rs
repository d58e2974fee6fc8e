//! `s2es`: the launcher. Parses the command line and hands over to the library.

fn main() {
    std::process::exit(s2es_launch::cli::main());
}
