# PhysGraph's run log (physgraph_core/logs.py): its own messages at INFO into
# <run dir>/physgraph.log, warnings and errors also as bare lines on stderr; other
# libraries only from WARNING (hydra.verbose=true shows everything). stdout keeps the
# progress bars and the summary table.
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
  brief:
    format: '%(message)s'
filters:
  console:
    (): physgraph_core.logs.ConsoleFilter
handlers:
  console:
    class: logging.StreamHandler
    level: WARNING  # the terminal shows warnings and errors; the run log has everything
    formatter: brief
    filters: [console]
    stream: ext://sys.stderr
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: WARNING
  handlers: [console, file]
loggers:
  physgraph:
    level: INFO
  physgraph_core:
    level: INFO
  physgraph_plugins:
    level: INFO
disable_existing_loggers: false
