# Sourced by setup.sh: apt-get that waits for another apt or dpkg to let go of the package lock
# (unattended upgrades on a fresh machine hold it for minutes) instead of failing with apt's raw
# "Could not get lock", and says that it waits.
APT_LOCK_WAIT_S=${APT_LOCK_WAIT_S:-1800}
APT_LOCK_POLL_S=${APT_LOCK_POLL_S:-5}

apt_run() {
    local waited=0 out status
    while true; do
        status=0
        out=$(apt-get -o DPkg::Lock::Timeout="$APT_LOCK_POLL_S" "$@" 2>&1) || status=$?
        [ "$status" -eq 0 ] && return 0
        if grep -qiE "could not get lock|unable to lock|is another process using it" <<<"$out" \
                && [ "$waited" -lt "$APT_LOCK_WAIT_S" ]; then
            if [ "$waited" -eq 0 ]; then
                echo "setup: another apt or dpkg holds the package lock; waiting for it to finish (up to $((APT_LOCK_WAIT_S / 60)) minutes) ..." >&2
            elif [ $((waited % 60)) -lt "$APT_LOCK_POLL_S" ]; then
                echo "setup: still waiting for the package lock ($((waited / 60)) min) ..." >&2
            fi
            sleep "$APT_LOCK_POLL_S"
            waited=$((waited + APT_LOCK_POLL_S))
            continue
        fi
        printf '%s\n' "$out" | tail -n 20 >&2
        echo "setup: apt-get $* failed (above)" >&2
        return "$status"
    done
}
