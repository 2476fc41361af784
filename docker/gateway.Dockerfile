# The gateway service image: the core package plus only the 'gateway' extra.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml constraints.txt README.md ./
COPY services ./services
RUN pip install --no-cache-dir -c constraints.txt ".[gateway]"
ENV PYTHONUNBUFFERED=1
