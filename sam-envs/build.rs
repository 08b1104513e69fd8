//! sam-envs' build script: makes the MuJoCo 3.17.0 shared library available, with no manual step.
//!
//! What it does, in order:
//! 1. Reads `MUJOCO_DYNAMIC_LINK_DIR` (inside the sam repository, `.cargo/config.toml` sets it to
//!    `third_party/mujoco`). `MUJOCO_STATIC_LINK_DIR` set: nothing to do. Neither set: nothing to
//!    do either - mujoco-rs, whose build script runs first, then found MuJoCo 3.17.0 through
//!    pkg-config (as `tools/install_mujoco.sh` installs it for crates that depend on sam) or
//!    stopped the build with its own message.
//! 2. If `libmujoco.so` in that directory is the repository's one-line linker script
//!    (`INPUT(libmujoco.so.3.17.0)`), the real `libmujoco.so.3.17.0` must sit beside it. When it is
//!    missing it is taken from the per-user cache (`$XDG_CACHE_HOME/sam` or `~/.cache/sam`), and
//!    when that is missing too, from the official `mujoco==3.17.0` wheel on PyPI (via
//!    `python3 -m pip download`, or a wheel you name in `SAM_MUJOCO_WHEEL`). The file is checked
//!    (size and SHA-256) and moved into place atomically; it is never downloaded again once present.
//! 3. If the directory is your own MuJoCo installation, it is used as it is.
//! 4. Emits an rpath to the directory for this package's own tests and examples (the other
//!    packages of the workspace emit their own: `cargo::rustc-link-arg` reaches only the targets
//!    of the package whose build script prints it).
//!
//! mujoco-rs's own build script runs before this one; it only checks that `libmujoco.so` exists,
//! which the committed linker script satisfies. Linking happens after this script has run, so the
//! real library is in place in time.

use std::env;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

const LIB_NAME: &str = "libmujoco.so.3.17.0";
const LIB_SIZE: u64 = 7_252_544;
const LIB_SHA256: &str = "23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad";
const LINKER_SCRIPT: &str = "INPUT(libmujoco.so.3.17.0)";
const WHEEL_MEMBER: &str = "mujoco/libmujoco.so.3.17.0";

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=MUJOCO_STATIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=SAM_MUJOCO_WHEEL");
    println!("cargo::rerun-if-env-changed=DOCS_RS");
    if env::var_os("DOCS_RS").is_some() || env::var_os("MUJOCO_STATIC_LINK_DIR").is_some() {
        return;
    }
    let Some(dir) = env::var_os("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from) else {
        // mujoco-rs found MuJoCo through pkg-config (it stops the build otherwise): the
        // system's library path serves at run time.
        return;
    };
    let script = dir.join("libmujoco.so");
    println!("cargo::rerun-if-changed={}", script.display());
    if is_our_linker_script(&script) {
        let lib = dir.join(LIB_NAME);
        println!("cargo::rerun-if-changed={}", lib.display());
        if let Err(msg) = ensure_library(&dir, &lib) {
            fail(&msg);
        }
    }
    let dir = dir.canonicalize().unwrap_or(dir);
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
}

fn fail(msg: &str) -> ! {
    eprintln!("\nerror: cannot provide the MuJoCo 3.17.0 library\n\n{msg}\n");
    std::process::exit(1);
}

fn is_our_linker_script(path: &Path) -> bool {
    fs::metadata(path).is_ok_and(|m| m.len() < 256)
        && fs::read_to_string(path).is_ok_and(|s| s.trim() == LINKER_SCRIPT)
}

/// Makes sure a verified `libmujoco.so.3.17.0` is at `lib`, fetching it if needed.
fn ensure_library(dir: &Path, lib: &Path) -> Result<(), String> {
    if verify(lib).is_ok() {
        return Ok(());
    }
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux")
        || env::var("CARGO_CFG_TARGET_ARCH").as_deref() != Ok("x86_64")
    {
        return Err(
            "The automatic MuJoCo download supports x86_64 Linux only. Set \
             MUJOCO_DYNAMIC_LINK_DIR to the lib/ directory of a MuJoCo 3.17.0 installation."
                .into(),
        );
    }
    // Serialise concurrent builds (several checkouts or target directories) with a lock file.
    let lock_path = dir.join(".fetch.lock");
    let lock = fs::File::create(&lock_path)
        .map_err(|e| format!("cannot create {}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| format!("cannot lock {}: {e}", lock_path.display()))?;
    if verify(lib).is_ok() {
        return Ok(()); // another build script fetched it while we waited
    }
    let cache = cache_dir().map(|c| c.join(LIB_NAME));
    if let Some(cached) = cache.as_ref().filter(|c| verify(c).is_ok()) {
        return install(cached, lib);
    }
    let fetched = fetch_from_wheel(dir)?;
    if let Some(cached) = &cache {
        // Best effort: a shared cache spares other clones the download.
        if let Some(parent) = cached.parent()
            && fs::create_dir_all(parent).is_ok()
        {
            let _ = install(&fetched, cached);
        }
    }
    let result = install(&fetched, lib);
    let _ = fs::remove_file(&fetched);
    result
}

fn cache_dir() -> Option<PathBuf> {
    env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .map(|c| c.join("sam"))
}

/// Checks size and SHA-256 of a candidate library file.
fn verify(path: &Path) -> Result<(), String> {
    use sha2::{Digest, Sha256};
    let meta = fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if meta.len() != LIB_SIZE {
        return Err(format!(
            "{} has {} bytes, expected {LIB_SIZE}",
            path.display(),
            meta.len()
        ));
    }
    let mut file = fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf).map_err(|e| e.to_string())?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    let digest: String = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if digest != LIB_SHA256 {
        return Err(format!(
            "{} has SHA-256 {digest}, expected {LIB_SHA256}",
            path.display()
        ));
    }
    Ok(())
}

/// Copies `src` to `dst` through a temporary name and an atomic rename.
fn install(src: &Path, dst: &Path) -> Result<(), String> {
    let tmp = dst.with_extension(format!("tmp{}", std::process::id()));
    fs::copy(src, &tmp).map_err(|e| format!("cannot copy to {}: {e}", tmp.display()))?;
    verify(&tmp)?;
    fs::rename(&tmp, dst).map_err(|e| format!("cannot rename to {}: {e}", dst.display()))
}

fn python() -> String {
    println!("cargo::rerun-if-env-changed=PYTHON");
    env::var("PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Downloads (or takes from `SAM_MUJOCO_WHEEL`) the official wheel and extracts the library.
/// The scratch directory is removed whatever happens.
fn fetch_from_wheel(dir: &Path) -> Result<PathBuf, String> {
    let work = dir.join(format!(".fetch.tmp{}", std::process::id()));
    let _ = fs::remove_dir_all(&work);
    fs::create_dir_all(&work).map_err(|e| format!("cannot create {}: {e}", work.display()))?;
    let result = extract_into(dir, &work);
    let _ = fs::remove_dir_all(&work);
    result
}

fn extract_into(dir: &Path, work: &Path) -> Result<PathBuf, String> {
    let wheel = match env::var_os("SAM_MUJOCO_WHEEL") {
        Some(w) => PathBuf::from(w),
        None => download_wheel(work)?,
    };
    let out = work.join(LIB_NAME);
    let code = format!(
        "import sys, zipfile\nwith zipfile.ZipFile(sys.argv[1]) as z:\n    \
         open(sys.argv[2], 'wb').write(z.read('{WHEEL_MEMBER}'))\n"
    );
    let status = Command::new(python())
        .arg("-c")
        .arg(code)
        .arg(&wheel)
        .arg(&out)
        .status()
        .map_err(|e| format!("cannot run python3 to unpack {}: {e}", wheel.display()))?;
    if !status.success() {
        return Err(format!(
            "could not extract {WHEEL_MEMBER} from {}",
            wheel.display()
        ));
    }
    verify(&out).map_err(|e| format!("the extracted library is not the expected one: {e}"))?;
    let dst = dir.join(format!("{LIB_NAME}.fetched{}", std::process::id()));
    fs::rename(&out, &dst).map_err(|e| e.to_string())?;
    Ok(dst)
}

fn download_wheel(work: &Path) -> Result<PathBuf, String> {
    eprintln!("sam: fetching libmujoco.so.3.17.0 from the PyPI wheel mujoco==3.17.0 (once)");
    let output = Command::new(python())
        .args(["-m", "pip", "download", "--no-deps", "--only-binary=:all:"])
        .args([
            "--platform",
            "manylinux_2_28_x86_64",
            "--python-version",
            "3.11",
        ])
        .args([
            "--implementation",
            "cp",
            "--abi",
            "cp311",
            "--disable-pip-version-check",
        ])
        .arg("--dest")
        .arg(work)
        .arg("mujoco==3.17.0")
        .output();
    let help = format!(
        "To fix this, do one of:\n  \
         - connect to the network (PyPI) and build again;\n  \
         - download the wheel elsewhere with\n      \
         python3 -m pip download --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
         --python-version 3.11 mujoco==3.17.0\n    \
         and build with SAM_MUJOCO_WHEEL=/path/to/mujoco-3.17.0-....whl;\n  \
         - copy {LIB_NAME} (sha256 {LIB_SHA256}) into {0} or into ~/.cache/sam/;\n  \
         - or set MUJOCO_DYNAMIC_LINK_DIR to the lib/ directory of your own MuJoCo 3.17.0.",
        work.parent().unwrap_or(work).display()
    );
    let output = output.map_err(|e| format!("cannot run `python3 -m pip`: {e}\n\n{help}"))?;
    if !output.status.success() {
        return Err(format!(
            "`python3 -m pip download mujoco==3.17.0` failed:\n{}\n{help}",
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    fs::read_dir(work)
        .map_err(|e| e.to_string())?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .ok_or_else(|| {
            format!(
                "pip reported success but left no wheel in {}",
                work.display()
            )
        })
}
