//! A run's processes as `/proc` shows them: the launcher spawns every role itself, so a run's
//! processes are its launcher's children (of its copy in a session of its own: [`of_run`]), and
//! their command lines name the role, the vehicle and the run's iceoryx2 prefix. `soak` samples
//! them; `stress` picks one to signal.

/// The children of process `parent`: (pid, command line).
pub fn children_of(parent: u32) -> Vec<(u32, Vec<String>)> {
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    rd.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| parent_of(pid) == Some(parent))
        .filter_map(|pid| {
            let raw = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
            let args = raw
                .split(|&b| b == 0)
                .filter(|a| !a.is_empty())
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            Some((pid, args))
        })
        .collect()
}

/// The processes of the run that `fleet run` process `launcher` started. They are the children of
/// its copy in a session of its own (src/session.rs), a child whose command line is the
/// launcher's own; or its own children, when it runs the run itself (`FLEET_OWN_SESSIONS=0`).
pub fn of_run(launcher: u32) -> Vec<(u32, Vec<String>)> {
    let own = std::fs::read(format!("/proc/{launcher}/cmdline")).ok();
    let mut out = Vec::new();
    for (pid, args) in children_of(launcher) {
        let copy = std::fs::read(format!("/proc/{pid}/cmdline")).ok() == own && own.is_some();
        if copy {
            out.extend(children_of(pid));
        } else {
            out.push((pid, args));
        }
    }
    out
}

/// Field 4 of /proc/PID/stat, after the parenthesized command (which may hold spaces).
fn parent_of(pid: u32) -> Option<u32> {
    let st = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &st[st.rfind(')')? + 2..];
    rest.split(' ').nth(1)?.parse().ok()
}

/// Whether process `pid` exists and is not a zombie (a zombie has ended; only its parent's
/// wait is missing).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|st| {
            let rest = &st[st.rfind(')')? + 2..];
            rest.split(' ')
                .next()
                .map(|state| state != "Z" && state != "X")
        })
        .unwrap_or(false)
}

/// The value after `flag` in `args`.
pub fn flag<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    let i = args.iter().position(|a| a == flag)?;
    args.get(i + 1).map(String::as_str)
}

/// A process's label as the launcher names it: its role, `agent <vehicle>` for an agent.
pub fn label(args: &[String]) -> Option<String> {
    let role = args.get(1)?;
    Some(match role.as_str() {
        "agent" => format!("agent {}", flag(args, "--vehicle")?),
        r => r.to_string(),
    })
}
