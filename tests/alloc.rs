//! Issue 22's allocation test: a small file whose header announces a
//! billion elements is refused quickly, before anything of that size is
//! allocated — measured with a counting global allocator (the peak of the
//! bytes live during the read).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::SeqCst) + l.size();
            PEAK.fetch_max(now, Ordering::SeqCst);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        LIVE.fetch_sub(l.size(), Ordering::SeqCst);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The tests of this file one at a time (the counter is global).
static ONE: Mutex<()> = Mutex::new(());

/// Read `bytes` as `name` with `read`; the error, the seconds and the
/// peak of the bytes allocated beyond those live before.
fn refused<T: std::fmt::Debug>(
    name: &str,
    bytes: &[u8],
    read: impl Fn(&std::path::Path) -> masque::Result<T>,
) -> (String, f64, usize) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    let base = LIVE.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let t = Instant::now();
    let r = read(&path);
    let seconds = t.elapsed().as_secs_f64();
    let peak = PEAK.load(Ordering::SeqCst) - base;
    let e = r.expect_err(name).to_string();
    (e, seconds, peak)
}

const MB: usize = 1 << 20;

#[test]
fn headers_announcing_a_billion_elements_are_refused_before_allocating() {
    let _one = ONE.lock().unwrap();
    // Binary STL: an 80-byte header, a count of 10^9 triangles, 16 bytes.
    let mut stl = vec![b' '; 80];
    stl.extend_from_slice(&1_000_000_000u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 16]);
    assert_eq!(stl.len(), 100);
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    let ply_empty = b"ply\nformat ascii 1.0\nelement junk 1000000000000000\nend_header\n".to_vec();
    let off = b"OFF\n1000000000000 1000000000000 0\n0 0 0\n".to_vec();
    let vtk = b"# vtk DataFile Version 3.0\nx\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 1000000000 float\n".to_vec();
    let vtu = br#"<VTKFile type="UnstructuredGrid"><UnstructuredGrid><Piece NumberOfPoints="1000000000000" NumberOfCells="1"><Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0</DataArray></Points></Piece></UnstructuredGrid></VTKFile>"#.to_vec();
    let surface = |p: &std::path::Path| masque::io::read_surface(p);
    let volume = |p: &std::path::Path| masque::io::read_tet_mesh(p);
    let cases: Vec<(&str, Vec<u8>, String, f64, usize)> = vec![
        (
            "billion.stl",
            stl.clone(),
            refused("billion.stl", &stl, surface),
        ),
        (
            "billion.ply",
            ply.clone(),
            refused("billion.ply", &ply, surface),
        ),
        (
            "empty_elements.ply",
            ply_empty.clone(),
            refused("empty_elements.ply", &ply_empty, surface),
        ),
        (
            "billion.off",
            off.clone(),
            refused("billion.off", &off, surface),
        ),
        (
            "billion.vtk",
            vtk.clone(),
            refused("billion.vtk", &vtk, volume),
        ),
        (
            "trillion.vtu",
            vtu.clone(),
            refused("trillion.vtu", &vtu, volume),
        ),
    ]
    .into_iter()
    .map(|(n, b, (e, s, p))| (n, b, e, s, p))
    .collect();
    for (name, bytes, e, seconds, peak) in &cases {
        println!(
            "{name}: {} bytes, refused in {:.3} ms, {peak} bytes allocated: {e}",
            bytes.len(),
            seconds * 1e3
        );
        assert!(e.contains(name), "{name}: the message names the file: {e}");
        // The issue's figure is 10 ms (printed above); the test guards
        // against a hang only, so a loaded machine does not fail it.
        assert!(*seconds < 1.0, "{name}: {seconds} s");
        assert!(*peak < 10 * MB, "{name}: {peak} bytes allocated");
    }
}
