# Stand-ins for what a stock Jazzy machine has and this one lacks (test/stock_jazzy.py).
# Each checks what it is asked; the Python part of each is test/stock_jazzy.py's.
set -e
git() {
    if [ "$1" != clone ] || [ $# -ne 3 ]; then
        echo "git stand-in: only 'git clone REPO DIR'" >&2; return 2
    fi
    "$PYTHON" "$STOCK_JAZZY" clone "$2" "$3"
}
rosdep() {
    if [ "$1" != install ]; then echo "rosdep stand-in: only 'rosdep install'" >&2; return 2; fi
    shift
    local from='' ignore='' yes=''
    while [ $# -gt 0 ]; do
        case "$1" in
            --from-paths) from="$2"; shift 2 ;;
            --ignore-src) ignore=1; shift ;;
            -y) yes=1; shift ;;
            *) echo "rosdep stand-in: unexpected argument $1" >&2; return 2 ;;
        esac
    done
    if [ "$from" != src ] || [ -z "$ignore" ] || [ -z "$yes" ]; then
        echo "rosdep stand-in: needs --from-paths src --ignore-src -y" >&2; return 2
    fi
    "$PYTHON" "$STOCK_JAZZY" rosdep "$from"
}
ros2() {
    if [ "$1" != launch ] || [ $# -lt 3 ]; then
        echo "ros2 stand-in: only 'ros2 launch PACKAGE FILE'" >&2; return 2
    fi
    "$PYTHON" "$STOCK_JAZZY" launch "$2" "$3"
}
