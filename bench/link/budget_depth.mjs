// The web client's own choice of renders in flight, for replay.py's
// `--depths auto`: reads one frame's figures a line on stdin (JSON:
// pixels, serverMs, bytes, roundTripMs, as marion.js hands them to the
// budget) and answers each with a line {"depth": N}, from the very
// FrameBudget the page runs. Its budget is set too large to scale the
// frames down: a replay's frames are of one size.
//
//     node bench/link/budget_depth.mjs [--max-depth N]
import {createInterface} from "node:readline";

import {FrameBudget} from "../../web-client/budget.js";

const options = {budgetMs: 1e9};
const at = process.argv.indexOf("--max-depth");
if (at > 0) {
    options.maxDepth = Number(process.argv[at + 1]);
}
const budget = new FrameBudget(options);
const lines = createInterface({input: process.stdin});
lines.on("line", (line) => {
    budget.observe(JSON.parse(line));
    process.stdout.write(JSON.stringify({depth: budget.pipelineDepth()}) + "\n");
});
