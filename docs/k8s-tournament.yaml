# A 10 000-match tournament as a Kubernetes Indexed Job: 100 completions,
# each pod plays its shard (JOB_COMPLETION_INDEX of --shard-count 100) and
# writes its rows as Parquet to a shared volume. Merge them afterwards with
#   mi20 tournament --merge /shards
# from any pod or machine that mounts the volume.
#
#   kubectl apply -f docs/k8s-tournament.yaml
#   kubectl wait --for=condition=complete job/mi20-tournament --timeout=2h
apiVersion: batch/v1
kind: Job
metadata:
  name: mi20-tournament
spec:
  completionMode: Indexed
  completions: 100
  parallelism: 20
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: mi20
          # An image with the mi20 binary and its runtime libraries
          # (OpenCV, libturbojpeg); build it from this repository.
          image: registry.example.org/mi20:latest
          command:
            - mi20
            - tournament
            - --home=one-three-rotational
            - --away=two-two-wings
            - --matches=10000
            - --duration=120
            - --first-seed=10001
            - --jobs=2
            - --shard-from-env
            - --shard-count=100
            - --export=/shards
          resources:
            requests: { cpu: "2", memory: 512Mi }
            limits: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: shards, mountPath: /shards }
      volumes:
        - name: shards
          persistentVolumeClaim:
            claimName: mi20-shards
