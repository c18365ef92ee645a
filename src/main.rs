fn main() -> std::process::ExitCode {
    // Mesa's device-select Vulkan layer (installed with mesa-vulkan-drivers) connects to a
    // Wayland display when adapters are enumerated, to learn the desktop's default GPU; on a
    // headless machine that prints "error: XDG_RUNTIME_DIR is invalid" for every field solved.
    // wespr ranks adapters itself, so the layer is switched off unless the user set it.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        // SAFETY: the first statement of main, before any thread exists that could read the
        // environment concurrently.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
    wespr::cli::main()
}
