// Open an mi20 report in headless Chromium (Debian's, through
// playwright-core), record every request the page makes, and take a
// screenshot. Prints one JSON object.
//
//   NODE_PATH=~/.cache/mi20/node/node_modules node report_check.cjs REPORT.html SHOT.png
const { chromium } = require("playwright-core");

(async () => {
  const [html, png] = process.argv.slice(2);
  const browser = await chromium.launch({
    executablePath: process.env.MI20_CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
  const page = await browser.newPage({ viewport: { width: 980, height: 1500 } });
  const requests = [];
  const failed = [];
  page.on("request", (r) => requests.push(r.url()));
  page.on("requestfailed", (r) => failed.push(r.url()));
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  await page.goto("file://" + html, { waitUntil: "load" });
  const result = {
    requests,
    failed,
    errors,
    title: await page.title(),
    svgs: await page.locator("svg").count(),
    sections: await page.locator("h2").allTextContents(),
    score: (await page.locator(".score").first().textContent()).trim(),
    // The rendered size of the first field plot, to know it was drawn.
    field_box: await page.locator("svg").first().boundingBox(),
  };
  await page.screenshot({ path: png });
  await browser.close();
  console.log(JSON.stringify(result));
})().catch((e) => { console.error(e); process.exit(1); });
