fn main() {
    println!("hexcue");
}
