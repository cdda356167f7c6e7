"""Writes docs/results.md: fixed text + the tables summarize.py prints now."""

import datetime
import subprocess
import sys
from pathlib import Path

R = Path(__file__).parent
ROOT = R.parent.parent
tables = subprocess.run(
    [sys.executable, str(R / "summarize.py")], capture_output=True, text=True, check=True
).stdout
head = (R / "doc_head.md").read_text()
tail = (R / "doc_tail.md").read_text()
stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
(ROOT / "docs/results.md").write_text(head.replace("{STAMP}", stamp) + "\n" + tables + "\n" + tail)
print("wrote docs/results.md")
