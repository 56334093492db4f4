//! `delta`: δ on every faded link against time (the fading the channel applied on each tick,
//! `/channel/links/<from>_<to>`, eq. 4.11), with the mean δ* the receiver knows; one panel per
//! link, up to [`MAX_PANELS`], else every link in one.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::panel::{Axes, Panel};
use super::style::{Drawn, Figure, INK, Scale, color, save};
use super::{Outcome, Run};

const WIDTH: u32 = 720;
const PANEL_HEIGHT: u32 = 240;
/// More faded links than this share one panel.
const MAX_PANELS: usize = 4;

struct Link {
    name: String,
    delta: Vec<(f64, f64)>,
    mean: Vec<(f64, f64)>,
}

struct Links {
    t: std::ops::Range<f64>,
    links: Vec<Link>,
}

pub(super) fn write(run: &Run, dir: &Path) -> anyhow::Result<Outcome> {
    let links: Vec<Link> = run
        .log
        .links
        .iter()
        .filter(|(_, rows)| rows.iter().any(|r| r.data.faded))
        .map(|(name, rows)| Link {
            name: name.replace('_', " → "),
            delta: rows.iter().map(|r| (r.data.t, r.data.delta)).collect(),
            mean: rows.iter().map(|r| (r.data.t, r.data.delta_mean)).collect(),
        })
        .collect();
    if links.is_empty() {
        return Ok(Outcome::Skipped("no link fades in this run".into()));
    }
    let fig = Links {
        t: run.t.clone(),
        links,
    };
    Ok(Outcome::Written(save(&fig, dir, "delta")?))
}

impl Links {
    fn panels(&self) -> usize {
        if self.links.len() <= MAX_PANELS {
            self.links.len()
        } else {
            1
        }
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        s: Scale,
        links: &[(usize, &Link)],
        title: &str,
    ) -> Drawn<DB> {
        let mut p = Panel::new(
            area,
            s,
            &Axes {
                x: self.t.clone(),
                y: 0.0..1.1,
                x_desc: "t [s]",
                y_desc: "δ",
                title: Some(title),
            },
        )?;
        for &(i, l) in links {
            p.line(
                &l.delta,
                color(i),
                1.0,
                false,
                Some(format!("δ, link {}", l.name)),
            )?;
        }
        for (k, &(_, l)) in links.iter().enumerate() {
            let label = (k == 0).then(|| "δ* (mean)".to_string());
            p.line(&l.mean, INK, 1.2, true, label)?;
        }
        p.finish()
    }
}

impl Figure for Links {
    fn size(&self) -> (u32, u32) {
        (WIDTH, PANEL_HEIGHT * self.panels() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, s: Scale) -> Drawn<DB> {
        let all: Vec<(usize, &Link)> = self.links.iter().enumerate().collect();
        if self.panels() == 1 {
            let title = if all.len() == 1 {
                format!("Fading on link {}", all[0].1.name)
            } else {
                format!("Fading on the {} faded links", all.len())
            };
            return self.panel(root, s, &all, &title);
        }
        let areas = root.split_evenly((all.len(), 1));
        for (link, area) in all.iter().zip(&areas) {
            let title = format!("Fading on link {}", link.1.name);
            self.panel(area, s, std::slice::from_ref(link), &title)?;
        }
        Ok(())
    }
}
