# Example: validate the controllers against many plants on every push.
# Each suite's verdicts become JUnit test results and a job summary; the job fails (exit code 1)
# when any criterion fails or any run errors.
name: validate

on: [push, pull_request]

jobs:
  validate:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    strategy:
      fail-fast: false
      matrix:
        suite: [validate_longitudinal, validate_lateral, validate_lateral_robust]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install cosim and build the FMUs
        run: |
          python -m pip install -e ".[dask]"
          cosim build-fmus
      - name: Run the validation suite
        run: cosim validate scenarios/${{ matrix.suite }}.yaml --out out/${{ matrix.suite }} --workers 2
      - name: Job summary
        if: always()
        run: cat out/${{ matrix.suite }}/summary.md >> "$GITHUB_STEP_SUMMARY"
      - name: Test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: out/${{ matrix.suite }}/junit.xml
      - name: Keep the reports and results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: ${{ matrix.suite }}
          path: |
            out/${{ matrix.suite }}/report.html
            out/${{ matrix.suite }}/summary.md
            out/${{ matrix.suite }}/junit.xml
            out/${{ matrix.suite }}/verdicts.csv
