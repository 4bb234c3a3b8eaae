fn main() {
    eprintln!("maglev-controller: the real-time controller process is not built yet");
    std::process::exit(2);
}
