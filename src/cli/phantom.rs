//! `masque phantom`: generate a database of synthetic subjects.

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, default_value_t = 26)]
    pub subjects: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Icosphere level of the surfaces (5: 10,242 vertices per surface; 4 for quick runs).
    #[arg(long, default_value_t = 5)]
    pub level: usize,
    /// Prism layers through the soft tissue (default: 2 up to level 4, 3 at 5, 6 at 6).
    #[arg(long)]
    pub layers: Option<usize>,
    /// The database folder (emptied first when an earlier `masque phantom` wrote it).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// Replace what the output folder holds even if another program or command wrote it.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if !(2..=6).contains(&a.level) {
        anyhow::bail!(masque::Error::input("--level must be between 2 and 6"));
    }
    if a.layers.is_some_and(|l| !(1..=12).contains(&l)) {
        anyhow::bail!(masque::Error::input("--layers must be between 1 and 12"));
    }
    if a.subjects == 0 {
        anyhow::bail!(masque::Error::input("--subjects must be at least 1"));
    }
    super::say_replaced(&a.out, masque::io::own_folder(&a.out, "phantom", a.force)?);
    let bar = (!a.json).then(|| {
        let b = indicatif::ProgressBar::new(a.subjects as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("phantom {bar:30} {pos}/{len} subjects")
                .unwrap(),
        );
        b
    });
    let db = masque::phantom::write_database_layers(
        &a.out,
        a.subjects,
        a.seed,
        a.level,
        a.layers,
        &|k, _| {
            if let Some(b) = &bar {
                b.set_position(k as u64);
            }
        },
    )?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if a.json {
        return super::print_json(&db.subject);
    }
    println!(
        "wrote {} subjects to {} (db.toml)",
        db.subject.len(),
        a.out.display()
    );
    for s in &db.subject {
        println!(
            "  {}  {:<6} age {:>4.1}  bmi {:>4.1}  scale {:.3}",
            s.id, s.sex, s.age, s.bmi, s.scale
        );
    }
    Ok(())
}
