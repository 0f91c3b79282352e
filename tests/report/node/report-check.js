// Opens a quadland sweep report in Debian's headless Chromium (playwright-core drives the
// installed browser; nothing is downloaded) and checks what a person would see:
//   node report-check.js REPORT.html SCREENSHOT.png EXPECTED_TOUCHDOWNS EXPECTED_WORST
// Fails (exit 1) on any console error or warning, an uncaught exception, a request that leaves
// the file (the page must be self-contained), a missing section, the wrong number of touchdown
// points or worst-trial rows, a hover that does not mark its point, or a blank screenshot.
'use strict';
const path = require('path');
const { chromium } = require('playwright-core');

async function main() {
  const [html, png, touchdowns, worst] = process.argv.slice(2);
  if (!html || !png || touchdowns === undefined || worst === undefined) {
    console.error('usage: report-check.js REPORT.html SCREENSHOT.png TOUCHDOWNS WORST');
    process.exit(2);
  }
  const browser = await chromium.launch({
    executablePath: process.env.QL_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu'],
  });
  const problems = [];
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    page.on('console', (m) => {
      if (m.type() === 'error' || m.type() === 'warning') {
        problems.push(`console ${m.type()}: ${m.text()}`);
      }
    });
    page.on('pageerror', (e) => problems.push(`uncaught: ${e.message}`));
    page.on('request', (r) => {
      if (!r.url().startsWith('file:') && !r.url().startsWith('data:')) {
        problems.push(`request leaves the file: ${r.url()}`);
      }
    });
    await page.goto('file://' + path.resolve(html), { waitUntil: 'load' });
    const info = await page.evaluate(() => ({
      sections: Array.from(document.querySelectorAll('section')).map((s) => s.id),
      svgs: document.querySelectorAll('svg').length,
      touchdowns: document.querySelectorAll('#board-whole circle.td').length,
      zoomTouchdowns: document.querySelectorAll('#board-zoom circle.td').length,
      worst: document.querySelectorAll('table.worst tr[data-trial]').length,
      markers: document.querySelectorAll('#board-whole path.marker').length,
      wilson: (document.getElementById('wilson') || {}).textContent,
      width: document.documentElement.scrollWidth,
      height: document.documentElement.scrollHeight,
    }));
    console.log(JSON.stringify(info));
    for (const s of ['summary', 'cdf', 'touchdown', 'outcomes', 'worst', 'parameters']) {
      if (!info.sections.includes(s)) problems.push(`section ${s} missing`);
    }
    if (info.touchdowns !== Number(touchdowns) || info.zoomTouchdowns !== Number(touchdowns)) {
      problems.push(`touchdown points ${info.touchdowns}/${info.zoomTouchdowns}, want ${touchdowns}`);
    }
    if (info.worst !== Number(worst)) problems.push(`worst rows ${info.worst}, want ${worst}`);
    if (info.markers < 1) problems.push('no marker drawn on the board');
    if (!info.wilson || !/%/.test(info.wilson)) problems.push(`no Wilson interval: ${info.wilson}`);
    // Hovering the first worst-trial row marks its touchdown point (when it has one).
    const row = page.locator('table.worst tr[data-trial]').first();
    const trial = await row.getAttribute('data-trial');
    await row.hover();
    const marked = await page.evaluate((t) => ({
      points: document.querySelectorAll(`circle.td[data-trial="${t}"]`).length,
      marked: document.querySelectorAll(`circle.td.hl[data-trial="${t}"]`).length,
    }), trial);
    if (marked.points !== marked.marked) problems.push(`hover marked ${marked.marked} of ${marked.points}`);
    await page.mouse.move(0, 0);
    const shot = await page.screenshot({ path: png, fullPage: true });
    // Not blank: decode the screenshot in the browser and count pixels off the page background.
    const probe = await browser.newPage();
    const stats = await probe.evaluate(async (b64) => {
      const img = new Image();
      img.src = 'data:image/png;base64,' + b64;
      await img.decode();
      const c = document.createElement('canvas');
      c.width = img.width;
      c.height = img.height;
      const g = c.getContext('2d');
      g.drawImage(img, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      // Every fifth pixel: the share that differs from the most common colour (the background).
      const count = new Map();
      let n = 0;
      for (let i = 0; i < d.length; i += 4 * 5) {
        const k = (d[i] << 16) | (d[i + 1] << 8) | d[i + 2];
        count.set(k, (count.get(k) || 0) + 1);
        ++n;
      }
      const background = Math.max(...count.values());
      return { width: c.width, height: c.height, off_background: 1 - background / n,
               colours: count.size };
    }, shot.toString('base64'));
    console.log(JSON.stringify(stats));
    if (stats.width < 1000 || stats.height < 1500) problems.push(`screenshot ${stats.width} x ${stats.height}`);
    if (stats.off_background < 0.1) problems.push(`screenshot nearly blank (${stats.off_background})`);
    if (stats.colours < 50) problems.push(`screenshot has ${stats.colours} colours`);
  } finally {
    await browser.close();
  }
  if (problems.length) {
    for (const p of problems) console.error('report-check: ' + p);
    process.exit(1);
  }
  console.log('report-check: ok');
}

main().catch((e) => {
  console.error('report-check: ' + (e && e.stack ? e.stack : e));
  process.exit(1);
});
