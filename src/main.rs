//! The `expressgesture` binary: everything lives in the library; this only hands over.

fn main() -> std::process::ExitCode {
    expressgesture::cli::main()
}
