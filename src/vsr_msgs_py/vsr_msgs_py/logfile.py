"""A node's logger that writes each line it logs to a file too, as rcutils prints it
(`[LEVEL] [epoch.time] [node]: message`): a node hosted in a process that serves many
runs (vsr-campaign) logs into its own run's nodes.log, as a node process does."""
import os
import time

from rclpy.impl.logging_severity import LoggingSeverity

LEVELS = {"debug": LoggingSeverity.DEBUG, "info": LoggingSeverity.INFO, "warning": LoggingSeverity.WARN,
          "error": LoggingSeverity.ERROR, "fatal": LoggingSeverity.FATAL}


class FileLogger:
    """The ROS logger `logger`, whose enabled lines also go to the open file `file` (one
    write each, so lines of nodes and processes sharing the file do not mix)."""

    def __init__(self, logger, file):
        self.logger, self.fd = logger, file.fileno()

    def write(self, level: str, message: str) -> None:
        """Write `message` to the file if `level` (debug, info, warning, error, fatal) is enabled."""
        if self.logger.is_enabled_for(LEVELS[level]):
            name = "WARN" if level == "warning" else level.upper()
            os.write(self.fd, f"[{name}] [{time.time():.9f}] [{self.logger.name}]: {message}\n".encode())

    # Each level calls the ROS logger from a line of its own: rclpy keys a call site by its line, one level each.
    def debug(self, message: str, **options) -> bool:
        self.write("debug", message)
        return self.logger.debug(message, **options)

    def info(self, message: str, **options) -> bool:
        self.write("info", message)
        return self.logger.info(message, **options)

    def warning(self, message: str, **options) -> bool:
        self.write("warning", message)
        return self.logger.warning(message, **options)

    warn = warning

    def error(self, message: str, **options) -> bool:
        self.write("error", message)
        return self.logger.error(message, **options)

    def fatal(self, message: str, **options) -> bool:
        self.write("fatal", message)
        return self.logger.fatal(message, **options)

    def __getattr__(self, name: str):
        return getattr(self.logger, name)      # the rest of the ROS logger (name, level, child loggers)
