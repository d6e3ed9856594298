"""A local S3 server for tests and benchmarks: moto's, on 127.0.0.1 in a thread of this process."""

from __future__ import annotations

import logging
import os


class S3Server:
    """moto's S3 server on 127.0.0.1, in this process, with one bucket; ``env`` reaches it (the
    standard AWS variables, which botocore and so s3fs read). Its objects live in moto's memory,
    which outlives a ``restart`` of the server."""

    BUCKET = "takes"

    def __init__(self):
        from moto.server import ThreadedMotoServer
        logging.getLogger("werkzeug").setLevel(logging.ERROR)  # a line a request, otherwise
        self._make = ThreadedMotoServer
        self.server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
        self.server.start()
        self.host, self.port = self.server.get_host_and_port()
        self.env = {"AWS_ENDPOINT_URL": f"http://{self.host}:{self.port}", "AWS_ACCESS_KEY_ID": "testing",
                    "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1"}
        import boto3
        boto3.client("s3", endpoint_url=self.env["AWS_ENDPOINT_URL"], aws_access_key_id="testing",
                     aws_secret_access_key="testing", region_name="us-east-1").create_bucket(Bucket=self.BUCKET)
        self._n = 0

    def url(self, name: str) -> str:
        """A store location no test used before."""
        self._n += 1
        return f"s3://{self.BUCKET}/{os.getpid()}-{self._n}/{name}"

    def stop(self) -> None:
        self.server.stop()

    def start(self) -> None:
        self.server = self._make(ip_address=self.host, port=self.port, verbose=False)
        self.server.start()
