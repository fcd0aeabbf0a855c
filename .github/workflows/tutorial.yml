# The tutorial (docs/tutorial.md) as a CI job: every file it shows written, every command run in an
# empty folder with the exit codes it states (tests/support/tutorial.py); the job summary shows the
# tutorial suite's Markdown verdicts against its baseline.
name: tutorial

on: [push, pull_request]

jobs:
  tutorial:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install cosim
        run: python -m pip install -e .
      - name: Run the tutorial as written
        run: python tests/support/tutorial.py docs/tutorial.md out/tutorial
      - name: Job summary
        if: always()
        run: cat out/tutorial/out/again/summary.md >> "$GITHUB_STEP_SUMMARY"
      - name: Keep the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: tutorial
          path: |
            out/tutorial/out/again
            out/tutorial/out/slower/report.html
